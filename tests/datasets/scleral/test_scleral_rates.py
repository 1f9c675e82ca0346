"""The scleral task's sample rate comes from the store: a 2 kHz interrogator log gets 500 ms windows
of 1000 samples, a config that contradicts the store is refused, a store of mixed rates is refused."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

import pipelines.fold_loop as fold_loop
from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec
from datasets.scleral.importer import TextImportConfig, import_text_recordings
from datasets.scleral.rates import store_sample_rate, task_sample_rate
from datasets.scleral.schema import SCLERAL_SCHEMA
from datasets.scleral.simulator import USERS, run_trial
from datasets.store import DataValidationError, open_store
from datasets.store.writer import StoreWriter
from pipelines.families.scleral.evaluation import EventScoring
from pipelines.families.scleral.replay import load_predictor
from tests.conftest import ROOT, compose_cfg, tmp_overrides

FBG_COLS = [f"l{s}{f}" for s in (1, 2, 3) for f in (1, 2, 3)]


def interrogator_log(path: Path, user: str, seed: int, rate_hz: float, seconds: float = 12.0) -> Path:
    """A simulated 200 Hz trial written as an interrogator log at ``rate_hz``: absolute wavelengths
    (nm) interpolated onto the log's clock, time in ms."""
    rec = run_trial(USERS[user], seed)
    t = np.arange(0.0, min(seconds, float(rec["time"][-1])), 1.0 / rate_hz)
    shifts = rec["fbg"].reshape(len(rec["time"]), 6).astype(float)
    lam = np.stack([np.interp(t, rec["time"], shifts[:, j]) for j in range(6)], axis=1)
    lam = 1530.0 + 4.0 * np.arange(9) + np.concatenate([lam, np.zeros((len(t), 3))], axis=1) / 1000.0
    df = pd.DataFrame(lam, columns=FBG_COLS)
    df.insert(0, "time", t * 1000.0)
    df.to_csv(path, index=False, float_format="%.6f")
    return path


def import_cfg() -> TextImportConfig:
    return TextImportConfig(columns={"time": "time", "fbg": FBG_COLS}, time_format="ms", reference_samples=20, calibration="paper")


@pytest.fixture(scope="module")
def store_2khz(tmp_path_factory) -> Path:
    raw = tmp_path_factory.mktemp("raw2k")
    for user, trial, seed in (("U0", 0, 1), ("U0", 1, 2), ("U0", 2, 3), ("U0", 3, 4), ("U1", 0, 5)):
        interrogator_log(raw / f"{user}_{trial}.csv", user, seed, 2000.0)
    return import_text_recordings(str(raw / "*.csv"), raw / "lab.h5", import_cfg())


def dataset_cfg(*overrides: str):
    return compose_cfg("train", ["experiment=scleral_lstm_h500", *overrides]).dataset


@pytest.mark.slow
def test_the_importer_records_the_log_rate(store_2khz):
    store = open_store(store_2khz)
    assert set(store.manifest["sample_rate_hz"]) == {2000.0}
    for rid in store.recording_ids:
        assert store.attrs(rid, "force")["rate_hz"] == pytest.approx(2000.0)
    assert store_sample_rate(store) == pytest.approx(2000.0)


def test_every_ms_setting_is_converted_with_the_store_rate(store_2khz):
    store = open_store(store_2khz)
    cfg = dataset_cfg()
    assert cfg.sample_rate_hz is None  # by default the rate is not configured at all
    spec = WarningTaskSpec.for_store(cfg, store)
    # 500 ms history sampled at 40 Hz: 20 steps of 50 samples = 1000 samples; 500 ms horizon = 1000 samples
    assert (spec.sample_rate_hz, spec.history.history, spec.history.stride, spec.horizon) == (2000.0, 20, 50, 1000)
    assert spec.history.history * spec.history.stride == 1000
    assert (spec.train_step, spec.eval_step) == (50, 50)  # 25 ms training step, 40 Hz predictor
    scoring = EventScoring.from_config(cfg.events, spec.sample_rate_hz)
    assert (scoring.lookback, scoring.merge_gap, scoring.reaction) == (1000, 200, 500)  # 500, 100, 250 ms
    dm = ScleralWarningDataModule(store, ["U0-T000"], [], ["U1-T000"], spec)
    dm.setup()
    n = len(store.read("U1-T000", "force"))
    assert len(dm.sets["test"]) == len(range(951 - 1, n - 1000, 50))  # window span 19 * 50 + 1, full 1000-sample future


@pytest.mark.slow
def test_a_2khz_log_trains_with_500ms_windows(store_2khz, tmp_path):
    cfg = compose_cfg("train", ["experiment=scleral_lstm_h500", "size=smoke", "trainer.max_epochs=1", "callbacks.early_stopping_patience=0",
                                "trainer.enable_progress_bar=false", f"dataset.store={store_2khz}", "protocol.train_groups=[U0]",
                                "evaluation.n_plots=0", "name=lab_2khz", *tmp_overrides(tmp_path)])
    summary = fold_loop.run_experiment(cfg)
    assert summary["n_test_recordings.mean"] == 1.0 and "f1.mean" in summary
    ckpt = torch.load(tmp_path / "checkpoints/scleral/lab_2khz/holdout/best.ckpt", map_location="cpu", weights_only=False)
    task = ckpt["hyper_parameters"]["task"]
    assert task["sample_rate_hz"] == 2000.0 and task["horizon"] == 1000
    assert task["history"]["history"] * task["history"]["stride"] == 1000
    with pytest.raises(ValueError, match="trained on a 2000 Hz stream, the replay's simulated tool samples at 200 Hz"):
        load_predictor(tmp_path / "checkpoints/scleral/lab_2khz/holdout/best.ckpt", stream_rate_hz=200.0)  # the replay refuses it


@pytest.mark.slow
def test_a_config_that_contradicts_the_store_is_refused(store_2khz, tmp_path):
    store = open_store(store_2khz)
    with pytest.raises(DataValidationError) as err:
        task_sample_rate(dataset_cfg("dataset.sample_rate_hz=200"), store)
    msg = str(err.value)
    assert "dataset.sample_rate_hz=200 contradicts" in msg and "2000 Hz" in msg
    assert "dataset.sample_rate_hz=null" in msg and "dataset.sample_rate_hz=2000" in msg and err.value.field == "sample_rate_hz"
    assert task_sample_rate(dataset_cfg("dataset.sample_rate_hz=2000"), store) == 2000.0  # an agreeing setting is accepted
    # the fold loop takes the same path: refused before anything is trained
    cfg = compose_cfg("train", ["experiment=scleral_lstm_h500", "size=smoke", f"dataset.store={store_2khz}", "protocol.train_groups=[U0]",
                                "dataset.sample_rate_hz=200", "name=contradict", *tmp_overrides(tmp_path)])
    with pytest.raises(DataValidationError, match="contradicts the store"):
        fold_loop.run_experiment(cfg)
    assert not (tmp_path / "checkpoints/scleral/contradict").exists()


@pytest.mark.slow  # a train.py subprocess (~30 s on 2 busy cores); the same refusal is tested in-process above
def test_the_command_line_refusal_names_both_rates_and_the_override(store_2khz, tmp_path):
    proc = subprocess.run([sys.executable, "train.py", "experiment=scleral_lstm_h500", f"dataset.store={store_2khz}", "dataset.sample_rate_hz=200",
                           f"paths.root={tmp_path}", f"tracking.uri=sqlite:///{tmp_path}/mlflow.db", f"hydra.run.dir={tmp_path}/outputs"],
                          cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1 and "Traceback" not in out
    assert "dataset.sample_rate_hz=200 contradicts the store, recorded at 2000 Hz" in out and "dataset.sample_rate_hz=null" in out


@pytest.mark.slow
def test_a_checkpoint_of_another_rate_is_refused_on_a_store(store_2khz, smoke_store):
    spec_200 = WarningTaskSpec.for_store(dataset_cfg(), open_store(smoke_store))
    dm = ScleralWarningDataModule(open_store(store_2khz), [], [], ["U1-T000"], spec_200)
    with pytest.raises(DataValidationError, match="200 Hz stream.*at 2000 Hz"):
        dm.setup()


def _write(path: Path, rates: dict[str, float | None], manifest_rate: float | None = 200.0) -> Path:
    rng = np.random.default_rng(0)
    with StoreWriter(path, SCLERAL_SCHEMA) as w:
        for i, (rid, rate) in enumerate(rates.items()):
            n = 400
            meta = {"user": "U0", "trial": i, "condition": "C0", "sample_rate_hz": manifest_rate, "source": "test"}
            w.add(rid, {"time": np.arange(n) / (rate or manifest_rate or 200.0), "force": rng.normal(0, 10, (n, 2))}, meta,
                  rates=None if rate is None else {"time": rate, "force": rate})
    return path


def test_the_default_simulated_chain_is_unchanged(smoke_store, tmp_path):
    spec = WarningTaskSpec.for_store(dataset_cfg(), open_store(smoke_store))
    # the values the 200 Hz config gave before the rate came from the store
    assert spec == WarningTaskSpec(200.0, spec.history.__class__(20, 5), horizon=100, threshold_mN=160.0, fraction=0.1, train_step=5, eval_step=5)
    # the rate is the store's, not the config's: a 100 Hz store halves every sample count
    spec_100 = WarningTaskSpec.for_store(dataset_cfg(), open_store(_write(tmp_path / "s100.h5", {"a": 100.0, "b": 100.0})))
    assert (spec_100.sample_rate_hz, spec_100.horizon, spec_100.history.stride, spec_100.history.history) == (100.0, 50, 2, 25)


def test_a_store_of_mixed_rates_is_refused(tmp_path):
    store = open_store(_write(tmp_path / "mixed.h5", {"slow": 200.0, "slow2": 200.4, "fast": 1000.0}))
    with pytest.raises(DataValidationError, match=r"different sample rates \(200 Hz: 2 recording\(s\), e.g. 'slow'; 1000 Hz: 1 recording\(s\), e.g. 'fast'\)"):
        store_sample_rate(store)
    assert store_sample_rate(store, ["slow", "slow2"]) == pytest.approx(200.2)  # within 0.5 %: one rate


def test_rate_from_the_manifest_when_the_channel_has_none(tmp_path):
    assert store_sample_rate(open_store(_write(tmp_path / "m.h5", {"a": None}, manifest_rate=250.0))) == 250.0
    with pytest.raises(DataValidationError, match="no sample rate"):
        store_sample_rate(open_store(_write(tmp_path / "none.h5", {"a": None}, manifest_rate=None)))


def test_a_clock_with_gaps_or_bursts_is_refused_naming_the_recording(tmp_path):
    """A 2 kHz log that lost 30 ms would make every later window and horizon 30 ms off: refused at
    import (naming the file) and when a store's rate is read (naming the recording); jitter is not."""
    from datasets.scleral.rates import check_clock

    log = interrogator_log(tmp_path / "U0_0.csv", "U0", 1, 2000.0, seconds=3.0)
    df = pd.read_csv(log)
    df.drop(index=range(2000, 2060)).to_csv(tmp_path / "U0_1.csv", index=False, float_format="%.6f")   # 30 ms lost at t = 1 s
    log.unlink()
    with pytest.raises(DataValidationError, match=r"not regular at 2000 Hz: 1 time step\(s\).*t = 0\.9995 s \(30\.5 ms = 61 periods: a gap\)") as err:
        import_text_recordings(str(tmp_path / "*.csv"), tmp_path / "s.h5", import_cfg())
    assert err.value.file.endswith("U0_1.csv") and err.value.recording == "U0-T001" and not (tmp_path / "s.h5").exists()
    t = np.arange(1000) / 200.0
    check_clock(t + np.random.default_rng(0).uniform(-1e-3, 1e-3, 1000), 200.0, "f", "r")      # jitter of 0.2 periods: fine
    with pytest.raises(DataValidationError, match=r"a burst"):
        check_clock(np.sort(np.r_[t, 0.5001]), 200.0, "f", "r")
    with pytest.raises(DataValidationError, match=r"contradicts the recorded rate 1000 Hz"):
        check_clock(t, 1000.0, "f", "r")
    # a store written elsewhere with a gap: refused when its rate is read, naming the recording
    with StoreWriter(tmp_path / "gap.h5", SCLERAL_SCHEMA) as w:
        for rid, time in (("ok", t), ("gappy", np.r_[t[:500], t[520:]])):
            w.add(rid, {"time": time, "force": np.zeros((len(time), 2))}, {"user": "U0", "trial": 0, "condition": "C0",
                                                                          "sample_rate_hz": 200.0, "source": "test"},
                  rates={"time": 200.0, "force": 200.0})
    with pytest.raises(DataValidationError, match=r"recording 'gappy'.*a gap"):
        store_sample_rate(open_store(tmp_path / "gap.h5"))


def test_import_refuses_logs_of_different_rates(tmp_path):
    interrogator_log(tmp_path / "U0_0.csv", "U0", 1, 200.0, seconds=3.0)
    fast = interrogator_log(tmp_path / "U0_1.csv", "U0", 2, 1000.0, seconds=3.0)
    with pytest.raises(DataValidationError) as err:
        import_text_recordings(str(tmp_path / "*.csv"), tmp_path / "s.h5", import_cfg())
    assert err.value.file == str(fast) and "1000 Hz" in str(err.value) and "U0_0.csv' at 200 Hz" in str(err.value)
    assert not (tmp_path / "s.h5").exists()
