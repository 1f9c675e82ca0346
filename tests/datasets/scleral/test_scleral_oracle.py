"""The scleral ceiling ("oracle (not deployable)"): the simulator's hidden state, recorded per sample,
is what the oracle's windows read, of the same recording only; stores without it, streaming and export
refuse an oracle; the tables never make it the best row and state its headroom."""

import numpy as np
import pandas as pd
import pytest

from core.errors import DataValidationError
from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec, refuse_oracle
from datasets.scleral.schema import SCLERAL_SCHEMA
from datasets.scleral.simulator import USERS, VesselFollowingTrial
from datasets.store.reader import open_store
from datasets.store.writer import StoreWriter
from pipelines.families.scleral.reports import mark_and_margin
from tests.conftest import compose_cfg


def dataset_cfg(*overrides: str):
    return compose_cfg("train", ["experiment=scleral_oracle_h500", *overrides]).dataset


def test_the_hidden_state_is_the_lapse_and_misalignment_the_force_comes_from():
    user = USERS["U3"]
    trial = VesselFollowingTrial(user, seed=13)   # a vessel out to the periphery: the creep acts
    mis = []
    while not trial.done:
        trial.step(False)
        mis.append((trial.ex, trial.ey, trial.cx, trial.cy))
    rec = trial.record()
    state = rec["sim_state"]
    assert state.shape == (len(rec["time"]), 7)
    speed = np.hypot(state[:, 1], state[:, 2])
    in_lapse = state[:, 0] > 0
    assert in_lapse.any() and (~in_lapse).any()
    # a lapse drifts at the user's lapse speed (a unit direction), and only during a lapse
    np.testing.assert_allclose(speed[in_lapse], user.lapse_speed_mm_s, rtol=1e-5)
    assert np.all(speed[~in_lapse] == 0)
    # the time left falls by one sample per sample inside a lapse
    run = np.flatnonzero(in_lapse[:-1] & in_lapse[1:])
    np.testing.assert_allclose(state[run, 0] - state[run + 1, 0], 1 / 200, atol=1e-5)
    # the misalignment and creep columns are the trial's own pivot misalignment after each sample
    np.testing.assert_allclose(state[:, 3:], np.array(mis, dtype=np.float32), atol=1e-6)
    assert np.abs(state[:, 5:]).max() > 0   # the paper's behaviour creeps


def _store(path, states: dict[str, np.ndarray | None]):
    rng = np.random.default_rng(0)
    with StoreWriter(path, SCLERAL_SCHEMA) as w:
        for i, (rid, st) in enumerate(states.items()):
            n = 400
            arrays = {"time": np.arange(n) / 200.0, "force": rng.normal(100, 30, (n, 2))}
            if st is not None:
                arrays["sim_state"] = st
            w.add(rid, arrays, {"user": "U1", "trial": i, "condition": "C0", "sample_rate_hz": 200.0, "source": "test"})
    return open_store(path)


def test_the_oracle_windows_read_the_test_recordings_own_state_and_a_planted_swap_shows(tmp_path):
    rng = np.random.default_rng(1)
    sa, sb = rng.normal(size=(400, 7)).astype(np.float32), rng.normal(size=(400, 7)).astype(np.float32)
    own = _store(tmp_path / "own.h5", {"a": sa, "b": sb})
    spec = WarningTaskSpec.for_store(dataset_cfg(), own)
    assert spec.privileged == ("sim_lapse",) and spec.n_features == 6   # the lapse columns of sim_state
    full = WarningTaskSpec.for_store(dataset_cfg("dataset.privileged_channels=[sim_state]"), own)
    assert full.n_features == 10

    def test_windows(store, spec=spec):
        dm = ScleralWarningDataModule(store, [], [], ["a", "b"], spec)
        dm.setup()
        batch = dm.sets["test"].__getitems__(range(len(dm.sets["test"])))
        return store, batch

    store, batch = test_windows(open_store(tmp_path / "own.h5"))
    # reference: each window's rows are the recording's own force and state at the window's samples
    offsets = spec.history.offsets
    for k in range(0, len(batch["t"]), 7):
        rid = ["a", "b"][int(batch["rec"][k])]
        rows = int(batch["t"][k]) + offsets
        force = store.read(rid, "force")[rows]
        np.testing.assert_allclose(batch["x"][k, :, :2].numpy(), force, rtol=1e-6)
        np.testing.assert_allclose(batch["x"][k, :, 2].numpy(), np.hypot(force[:, 0], force[:, 1]), rtol=1e-5)
        np.testing.assert_array_equal(batch["x"][k, :, 3:].numpy(), store.read(rid, "sim_state")[rows][:, :3])
    _, fbatch = test_windows(own, full)
    k = len(fbatch["t"]) // 2
    rows = int(fbatch["t"][k]) + offsets
    np.testing.assert_array_equal(fbatch["x"][k, :, 3:].numpy(), own.read(["a", "b"][int(fbatch["rec"][k])], "sim_state")[rows])
    # planted mismatch: recording a carries b's state -> its windows differ from a's own state
    planted, pbatch = test_windows(_store(tmp_path / "swap.h5", {"a": sb, "b": sb}))
    in_a = pbatch["rec"].numpy() == 0
    assert not np.array_equal(pbatch["x"][in_a, :, 3:].numpy(), batch["x"][in_a, :, 3:].numpy())
    np.testing.assert_array_equal(pbatch["x"][in_a, :, :3].numpy(), batch["x"][in_a, :, :3].numpy())


def test_a_store_without_the_state_and_unknown_channels_are_refused(tmp_path):
    store = _store(tmp_path / "real.h5", {"a": None})
    spec = WarningTaskSpec.for_store(dataset_cfg(), store)
    dm = ScleralWarningDataModule(store, [], [], ["a"], spec)
    with pytest.raises(DataValidationError, match=r"recording 'a'.*field 'sim_state'.*no oracle"):
        dm.setup()
    with pytest.raises(ValueError, match=r"unknown.*valid: \[.*'sim_state'\]"):
        WarningTaskSpec.for_store(dataset_cfg("dataset.privileged_channels=[pivot]"), store)
    # a deployable model's spec reads force only, and an old checkpoint's task dict (no 'privileged') loads
    plain = WarningTaskSpec.for_store(compose_cfg("train", ["experiment=scleral_lstm_h500"]).dataset, store)
    assert plain.privileged == () and plain.n_features == 3
    old = plain.as_dict()
    old.pop("privileged")
    assert WarningTaskSpec.from_dict(old) == plain
    assert WarningTaskSpec.from_dict(spec.as_dict()) == spec
    refuse_oracle(plain, "x", "stream")  # no error
    with pytest.raises(ValueError, match="oracle.*sim_lapse.*cannot stream"):
        refuse_oracle(spec, "x", "stream")


def test_the_oracle_row_is_labelled_never_best_and_its_headroom_is_said():
    df = pd.DataFrame([
        {"experiment": "oracle", "model": "lstm", "baseline": False, "horizon_ms": "500", "protocol": "holdout", "_f1": 0.9},
        {"experiment": "lstm", "model": "lstm", "baseline": False, "horizon_ms": "500", "protocol": "holdout", "_f1": 0.6},
        {"experiment": "thr", "model": "thr", "baseline": True, "horizon_ms": "500", "protocol": "holdout", "_f1": 0.7},
    ])
    per_user = {"oracle": {"U1": 0.9, "U2": 0.8}, "lstm": {"U1": 0.6, "U2": 0.6}, "thr": {"U1": 0.7, "U2": 0.7}}
    table, notes = mark_and_margin(df, per_user, "_f1", "f1", {"oracle"})
    rows = table.set_index(table["experiment"].str.strip("*"))
    assert rows.loc["oracle", "experiment"] == "oracle" and rows.loc["thr", "experiment"] == "**thr**"   # the baseline is best
    assert rows.loc["oracle", "model"] == "lstm: oracle (not deployable)" and rows.loc["lstm", "model"] == "lstm"
    assert rows.loc["oracle", "margin_vs_best_baseline"].startswith("headroom +0.150")
    assert rows.loc["lstm", "margin_vs_best_baseline"].startswith("-0.100")
    assert any("headroom of the ceiling oracle" in n and "thr" in n for n in notes)
    assert any("baseline thr has the best f1" in n for n in notes)
    # without the oracle flag the same row would be the best: the flag is what keeps it out
    plain, _ = mark_and_margin(df, per_user, "_f1", "f1")
    assert "**oracle**" in set(plain["experiment"])
