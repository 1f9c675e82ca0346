"""Perforation simulator, issue-10 review: exploratory pushes stop on what the operator perceives
(not on the film's force at the tear), how often they still reach level 1 (measured against an
independent recomputation from the true force), event-free demonstrations in the store and the
stratified folds that keep perforating demonstrations in train / val / test."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from omegaconf import OmegaConf

from datasets.perforation.datamodule import PerforationDataModule, RiskTaskSpec
from datasets.perforation.frontend import FrontEndParams
from datasets.perforation.generate import demonstration_seed, simulate_demonstration, simulate_store
from datasets.perforation.labels import EVENT_FREE
from datasets.perforation.physics import FilmPopulation
from datasets.perforation.simulator import DemonstrationOperator, run_session
from datasets.store.reader import open_store
from pipelines.protocols import build_folds


def _session(film, seed=21, n_pushes=4):
    rng = np.random.default_rng(seed)
    op = DemonstrationOperator(rng, n_pushes, film)
    return op, run_session(op, film, rng)


def test_exploratory_pushes_do_not_depend_on_the_tear_deflection():
    film = FilmPopulation().draw(np.random.default_rng(3))
    early, late = replace(film, x_perforation_mm=5.0), replace(film, x_perforation_mm=7.5)
    assert early.static_force(5.0) < 0.6 * late.static_force(7.5)  # f_p differs a lot between the two films
    op_a, a = _session(early)
    op_b, b = _session(late)
    assert op_a.press_log == op_b.press_log and len(op_a.press_log) == 3
    start = int(np.searchsorted(a.arrays["time"], op_a.exploratory_end_t))
    assert start == int(np.searchsorted(b.arrays["time"], op_b.exploratory_end_t)) and start > 1000
    for ch in ("force", "depth", "force_true"):
        np.testing.assert_array_equal(a.arrays[ch][:start], b.arrays[ch][:start])
    assert a.perforation_index < b.perforation_index  # the perforating push itself does see the difference


def _exploratory_peak(arrays, meta):
    """Largest true force before the perforating push (it starts after the last out-of-contact sample) over f_p."""
    n = meta["perforation_index"]
    f = arrays["force_true"][:n]
    last_start = np.flatnonzero(f <= 0.0)[-1]
    return float(f[:last_start].max() / meta["f_p"])


def test_how_often_exploratory_pushes_reach_level_1():
    peaks = []
    for i in range(24):
        arrays, meta = simulate_demonstration(demonstration_seed(0, i), 4)
        peak = _exploratory_peak(arrays, meta)
        assert meta["exploratory_peak_over_f_p"] == pytest.approx(peak, rel=1e-6)
        peaks.append(peak)
    peaks = np.array(peaks)
    assert peaks.min() > 0.02                 # there were exploratory pushes
    assert 0.06 < np.median(peaks) < 0.15     # light for most films
    assert (peaks >= 0.2).sum() == 1          # but not by construction: one soft film (D005 of the default store) reaches level 1
    assert peaks.max() < 0.3


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return open_store(simulate_store(tmp_path_factory.mktemp("perf_free") / "p.h5", 12, 4, seed=0, progress=False, n_event_free=4))


def test_event_free_demonstrations_in_the_store(store):
    m = store.manifest.set_index("recording_id")
    free = [r for r in m.index if r.startswith("E")]
    assert len(free) == 4 and not m.loc[free, "perforated"].astype(bool).any() and m.loc[free, "f_p"].isna().all()
    assert m.drop(index=free)["perforated"].astype(bool).all()
    for rid in free:
        f_true = store.read(rid, "force_true")
        assert int(m.loc[rid, "perforation_index"]) == len(f_true)
        assert np.all(np.abs(np.diff(f_true)) < 0.5)  # no tear: no sudden drop anywhere
        assert 0.1 < m.loc[rid, "peak_over_f_tear"] < 0.4  # a firm press, below level 2 of its own film
    dm = PerforationDataModule(store, ["D000", "D001", "E000"], ["D002"], ["D003", "E001"], RiskTaskSpec(train_step=8), FrontEndParams())
    dm.setup()
    assert dm.event_free_ids("test") == ["E001"] and np.all(dm.recordings["E001"].levels == EVENT_FREE)
    _, y, rec, _ = dm.arrays("train")
    assert "E000" not in set(rec) and EVENT_FREE not in set(y)


def test_default_folds_keep_perforating_demonstrations_everywhere(store):
    protocol = OmegaConf.to_container(OmegaConf.load("conf/protocol/kfold_demonstration.yaml"))
    m = store.manifest
    perforated = set(m.loc[m["perforated"].astype(bool), "recording_id"])
    folds = build_folds(m, protocol, 0)
    assert len(folds) == 4
    assert sorted(r for f in folds for r in f.test) == sorted(m["recording_id"])
    for f in folds:
        assert all(any(r in perforated for r in part) for part in (f.train, f.val, f.test)), f
        assert sum(r not in perforated for r in f.test) == 1  # stratified: one event-free demonstration tested per fold


def test_training_note_says_what_the_models_fit_on():
    from pipelines.families.perforation.tables import _with_total, training_note

    folds = [("fold0", {"n_train_recordings": 10, "n_val_recordings": 2, "n_train_perforated": 8, "n_val_perforated": 1}),
             ("fold1", {"n_train_recordings": 10, "n_val_recordings": 2, "n_train_perforated": 7, "n_val_perforated": 2})]
    note = training_note(_with_total(folds))
    assert "2 of the 12 recordings outside the test fold" in note and "fit on 7-8 perforating" in note and "holds 1-2" in note
    assert training_note([("fold0", {"n_train_recordings": 9})]) == ""
