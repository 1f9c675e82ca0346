"""Perforation settings in seconds at the store's rate (issue 22, item 5): the steps and the model
window convert at 1000 Hz to exactly the former sample counts, scale with a store of another rate,
the former sample-count keys are refused naming their replacement, and a ``dataset.sample_rate_hz``
that contradicts the store is refused naming both rates. Table I of a forward-filter experiment
says so in its title."""

from __future__ import annotations

import glob
from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from core.errors import DataValidationError
from datasets.perforation.rates import store_sample_rate, task_durations, task_sample_rate
from datasets.perforation.schema import PERFORATION_SCHEMA
from datasets.store.reader import open_store
from datasets.store.writer import StoreWriter
from pipelines.families.perforation.adapter import PerforationFamily, task_spec
from pipelines.protocols import Fold
from tests.conftest import compose_cfg

ROOT = Path(__file__).resolve().parents[3]
EXPERIMENTS = sorted(Path(p).stem for p in glob.glob(str(ROOT / "conf/experiment/perforation_*.yaml")))
# the sample counts every experiment used before the settings were given in seconds
FORMER = {"train_step": 4, "eval_step": 1, "val_step": 4}
FORMER_WINDOW = {"perforation_gru": (20, 5)}


def store(path: Path, rates: dict[str, float], n: int = 400) -> Path:
    with StoreWriter(path, PERFORATION_SCHEMA) as w:
        for i, (rid, fs) in enumerate(rates.items()):
            t = np.arange(n) / fs
            w.add(rid, {"time": t, "force": np.linspace(0, 2, n).astype(np.float32), "depth": np.linspace(0, 4, n)},
                  {"demonstration": i, "operator": "O1", "f_p": 2.0, "perforation_index": n - 10, "perforation_source": "test",
                   "sample_rate_hz": fs, "source": "test"}, rates={"time": fs, "force": fs, "depth": fs})
    return path


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_seconds_give_the_former_sample_counts_at_1000_hz(experiment):
    spec = task_spec(compose_cfg("train", [f"experiment={experiment}"]), 1000.0)
    history, stride = FORMER_WINDOW.get(experiment, (1, 1))
    assert (spec.train_step, spec.eval_step, spec.val_step) == (FORMER["train_step"], FORMER["eval_step"], FORMER["val_step"])
    assert (spec.history, spec.history_stride) == (history, stride)


def test_a_2_khz_store_doubles_the_samples():
    spec = task_spec(compose_cfg("train", ["experiment=perforation_gru"]), 2000.0)
    assert (spec.train_step, spec.eval_step, spec.val_step, spec.history, spec.history_stride) == (8, 2, 8, 20, 10)
    assert task_durations({}, {}, 500.0) == {"train_step": 1, "val_step": 1, "eval_step": 1, "history": 1, "history_stride": 1}
    with pytest.raises(ValueError, match="dataset.sampling.train_step_s=0.0: a duration in seconds must be positive"):
        task_durations({"train_step_s": 0.0}, {}, 1000.0)


def test_former_sample_count_keys_are_refused_naming_the_new_key():
    with pytest.raises(ValueError, match=r"dataset.sampling.train_step \(samples\) is replaced by dataset.sampling.train_step_s .*"
                                         r"1000 Hz: train_step=8 is train_step_s=0.008"):
        task_spec(compose_cfg("train", ["experiment=perforation_table1", "+dataset.sampling.train_step=8"]), 1000.0)
    with pytest.raises(ValueError, match=r"model.window.history \(steps\) is replaced by model.window.history_s"):
        task_spec(compose_cfg("train", ["experiment=perforation_gru", "+model.window.history=40"]), 1000.0)
    with pytest.raises(ValueError, match=r"model.window.stride \(samples\) is replaced by model.window.stride_s"):
        task_durations({}, {"stride": 5}, 1000.0)


def test_the_rate_comes_from_the_store_and_a_contradicting_one_is_refused(tmp_path):
    s = open_store(store(tmp_path / "s.h5", {"A": 2000.0, "B": 2000.0}))
    assert store_sample_rate(s) == 2000.0
    assert task_sample_rate(OmegaConf.create({"sample_rate_hz": None}), s) == 2000.0
    assert task_sample_rate(OmegaConf.create({"sample_rate_hz": 2000}), s) == 2000.0
    with pytest.raises(DataValidationError, match=r"dataset.sample_rate_hz=1000 contradicts the store, recorded at 2000 Hz.*"
                                                  r"dataset.sample_rate_hz=null\) or set dataset.sample_rate_hz=2000") as err:
        task_sample_rate(OmegaConf.create({"sample_rate_hz": 1000}), s)
    assert err.value.field == "sample_rate_hz" and "s.h5" in str(err.value)
    mixed = open_store(store(tmp_path / "m.h5", {"A": 1000.0, "B": 2000.0}))
    with pytest.raises(DataValidationError, match=r"different sample rates \(1000 Hz: 1 recording\(s\), e.g. 'A'; 2000 Hz"):
        store_sample_rate(mixed)
    # the family's fold data: the store's rate converts the steps; the configured default (null) agrees with any store
    cfg = compose_cfg("train", ["experiment=perforation_gru"])
    assert cfg.dataset.sample_rate_hz is None
    dm = PerforationFamily().datamodule(cfg, s, Fold("f0", ("A",), (), ("B",)))
    assert (dm.spec.train_step, dm.spec.history_stride, dm.base_front_end.sample_rate_hz) == (8, 10, 2000.0)
    cfg.dataset.sample_rate_hz = 1000
    with pytest.raises(DataValidationError, match="contradicts the store"):
        PerforationFamily().datamodule(cfg, s, Fold("f0", ("A",), (), ("B",)))


def test_table1_title_names_the_features(tmp_path):
    from pipelines.families.perforation.tables import write_table1

    fold = {"n_level0": 10, "correct_level0": 9, "acc_level0": 0.9, "n_level1": 2, "correct_level1": 1, "acc_level1": 0.5,
            "n_level2": 4, "correct_level2": 4, "acc_level2": 1.0}
    write_table1([("fold0", fold)], tmp_path / "a", "perforation_online", features="filter")
    assert "### Table I (perforation_online): results of cross validation, forward-filter features" in (
        tmp_path / "a/table1_cross_validation.md").read_text()
    write_table1([("fold0", fold)], tmp_path / "b", "perforation_table1")
    assert "results of cross validation, offline features (Kalman smoother), as the paper" in (tmp_path / "b/table1_cross_validation.md").read_text()
    cfg = compose_cfg("train", ["experiment=perforation_online"])
    PerforationFamily().experiment_tables(cfg, [("fold0", fold)], tmp_path / "c")
    assert "forward-filter features" in (tmp_path / "c/table1_cross_validation.md").read_text().splitlines()[0]
