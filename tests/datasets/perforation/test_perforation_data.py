"""Perforation data: labels by hand, the simulator's physics, perforation detection, the importer
(layouts and bad input), the fold datamodule."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from core.errors import DataValidationError
from datasets.perforation.datamodule import PerforationDataModule, RiskTaskSpec
from datasets.perforation.frontend import FEATURES, FrontEndParams
from datasets.perforation.generate import simulate_demonstration, simulate_store
from datasets.perforation.importer import DropDetection, PerforationImportConfig, detect_perforation, import_demonstrations
from datasets.perforation.labels import pre_perforation, risk_levels
from datasets.perforation.physics import FilmParams, MembraneFilm
from datasets.store.reader import open_store
from tests.conftest import assert_distributed_batches_keep_their_size


def test_risk_levels_by_hand():
    f_p = 5.0  # thresholds 1.0 and 2.0 N
    f = np.array([0.0, 0.99, 1.0, 1.5, 1.999, 2.0, 4.9, -0.1])
    np.testing.assert_array_equal(risk_levels(f, f_p, 0.2, 0.4), [0, 0, 1, 1, 1, 2, 2, 0])
    np.testing.assert_array_equal(pre_perforation(5, 3), [True, True, True, False, False])
    with pytest.raises(ValueError):
        risk_levels(f, 0.0)
    with pytest.raises(ValueError):
        risk_levels(f, 1.0, 0.5, 0.4)


def test_film_law_and_tear():
    p = FilmParams()
    film = MembraneFilm(p)
    assert film.force(0.0, -1.0, 5.0) == 0.0
    x = 3.0
    assert film.force(0.0, x, 0.0) == pytest.approx(p.k1_N_per_mm * x + p.k3_N_per_mm3 * x**3)
    # stiffening: the secant stiffness grows with depth
    assert p.static_force(5.0) / 5.0 > 2 * p.static_force(2.0) / 2.0
    f_tear = film.force(1.0, p.x_perforation_mm, 10.0)
    assert film.perforated and film.f_perforation == pytest.approx(f_tear)
    assert film.force(1.0 + 0.02, p.x_perforation_mm + 0.2, 10.0) < 0.3 * f_tear  # the sudden drop


def test_demonstration_is_deterministic_and_perforates():
    a1, m1 = simulate_demonstration(5, 3)
    a2, m2 = simulate_demonstration(5, 3)
    np.testing.assert_array_equal(a1["force"], a2["force"])
    assert m1 == m2
    i = m1["perforation_index"]
    f_true = a1["force_true"]
    assert f_true[i - 1] == pytest.approx(m1["f_p"])        # the peak is the last pre-perforation sample
    assert f_true[i + 20] < 0.3 * m1["f_p"]                 # and the force collapses right after
    noise = a1["force"][:i] - f_true[:i]
    assert 0.03 < noise.std() < 0.12 and np.percentile(np.abs(noise - noise.mean()), 99) < 0.25  # ~0.2 N accuracy
    levels = risk_levels(f_true[:i], m1["f_p"])
    assert (levels == 0).mean() > 0.8 and (levels == 2).sum() > 50
    assert np.all(np.diff(a1["time"]) > 0)


def test_detect_perforation_on_a_synthetic_drop():
    fs = 1000.0
    t = np.arange(2000)
    f = np.where(t < 1500, 3.0 * (t / 1500) ** 3, 0.2)
    f = f + np.random.default_rng(0).normal(0, 0.03, len(t))
    idx, f_p = detect_perforation(f, fs, DropDetection())
    assert abs(idx - 1500) <= 3 and f_p == pytest.approx(3.0, abs=0.1)
    assert detect_perforation(np.linspace(0, 3, 2000), fs, DropDetection()) is None


def write_csv(path, rows, header="time,force,depth"):
    path.write_text((header + "\n" if header else "") + "\n".join(",".join(f"{v:.6f}" for v in r) for r in rows) + "\n")


def demo_rows(seed=3):
    arrays, meta = simulate_demonstration(seed, 2)
    return np.stack([arrays["time"], arrays["force"], arrays["depth"]], axis=1), meta


def config(**kw):
    base = {"columns": {"time": "time", "force": "force", "depth": "depth"}}
    base.update(kw)
    return PerforationImportConfig.from_config(base)


def test_import_text_detects_the_perforation(tmp_path):
    rows, meta = demo_rows()
    write_csv(tmp_path / "O2_7.csv", rows)
    out = import_demonstrations(str(tmp_path / "*.csv"), tmp_path / "store.h5", config())
    store = open_store(out)
    row = store.manifest.iloc[0]
    assert row["recording_id"] == "O2-D007" and row["operator"] == "O2" and row["perforation_source"] == "detected"
    assert abs(int(row["perforation_index"]) - meta["perforation_index"]) <= 10
    assert row["f_p"] == pytest.approx(meta["f_p"], rel=0.1)
    np.testing.assert_allclose(store.read("O2-D007", "force"), rows[:, 1], atol=1e-5)


def test_import_headerless_indices_scales_and_marker_column(tmp_path):
    rows, meta = demo_rows()
    marker = (np.arange(len(rows)) >= meta["perforation_index"]).astype(float)
    table = np.column_stack([rows[:, 0] * 1000, rows[:, 2] / 1000, rows[:, 1] * 1000, marker])  # ms, m, mN
    (tmp_path / "O1_1.txt").write_text("\n".join(";".join(f"{v:.6f}" for v in r) for r in table) + "\n")
    cfg = config(delimiter=";", header=False, time_format="ms", force_scale=1e-3, depth_scale=1e3,
                 columns={"time": 0, "force": 2, "depth": 1, "perforation": 3})
    store = open_store(import_demonstrations([tmp_path / "O1_1.txt"], tmp_path / "s.h5", cfg))
    row = store.manifest.iloc[0]
    assert row["perforation_source"] == "column" and int(row["perforation_index"]) == meta["perforation_index"]
    np.testing.assert_allclose(store.read("O1-D001", "depth"), rows[:, 2], atol=1e-5)
    np.testing.assert_allclose(store.read("O1-D001", "time"), rows[:, 0], atol=1e-6)


def test_import_hdf5(tmp_path):
    rows, meta = demo_rows()
    with h5py.File(tmp_path / "O3_2.h5", "w") as h5:
        h5["t"], h5["fz"], h5["z"], h5["v"] = rows[:, 0], rows[:, 1], rows[:, 2], np.gradient(rows[:, 2]) * 1000
    cfg = config(format="hdf5", columns={"time": "t", "force": "fz", "depth": "z", "velocity": "v"})
    store = open_store(import_demonstrations(str(tmp_path / "*.h5"), tmp_path / "s.h5", cfg))
    assert store.has_channel("O3-D002", "velocity")
    assert store.manifest.iloc[0]["perforation_source"] == "detected"


@pytest.mark.parametrize("case,message,field", [
    ("missing_column", "column 'force' for 'force' not found", "force"),
    ("bad_number", "line 4: value 'abc' is not a finite number", "depth"),
    ("no_drop", "no perforation found", "force"),
    ("time_back", "timestamps not strictly increasing", "time"),
])
def test_import_errors_name_file_record_field_and_write_nothing(tmp_path, case, message, field):
    rows, _ = demo_rows()
    path = tmp_path / "O1_1.csv"
    if case == "missing_column":
        write_csv(path, rows[:, [0, 2]], header="time,depth")
    else:
        text_rows = [[f"{v:.6f}" for v in r] for r in rows]
        if case == "bad_number":
            text_rows[2][2] = "abc"
        if case == "no_drop":
            text_rows = [[f"{r[0]:.6f}", f"{0.001 * i:.6f}", f"{r[2]:.6f}"] for i, r in enumerate(rows)]
        if case == "time_back":
            text_rows[10][0] = text_rows[5][0]
        path.write_text("time,force,depth\n" + "\n".join(",".join(r) for r in text_rows) + "\n")
    out = tmp_path / "store.h5"
    # without require_event a trace without a drop is an event-free recording (tests/datasets/perforation/test_perforation_import.py)
    cfg = config(detection={"require_event": True}) if case == "no_drop" else config()
    with pytest.raises(DataValidationError) as err:
        import_demonstrations([path], out, cfg)
    e = err.value
    assert message in str(e) and str(path) in str(e) and e.recording == "O1-D001" and e.field == field
    assert not out.exists() and not list(tmp_path.glob(".store.h5*"))


@pytest.fixture(scope="module")
def small_store(tmp_path_factory):
    return simulate_store(tmp_path_factory.mktemp("perf") / "p.h5", 4, 2, seed=1, progress=False)


def test_datamodule_keeps_pre_perforation_samples_and_fits_on_train(small_store):
    store = open_store(small_store)
    ids = store.recording_ids
    dm = PerforationDataModule(store, ids[:3], [], ids[3:], RiskTaskSpec(train_step=4), FrontEndParams())
    dm.setup()
    man = store.manifest.set_index("recording_id")
    for rid in ids:
        assert len(dm.recordings[rid].levels) == man.loc[rid, "perforation_index"]
    X, y, rec, t = dm.arrays("train")
    assert X.shape[1] == len(FEATURES) == 7 and len(X) == sum((int(man.loc[r, "perforation_index"]) + 3) // 4 for r in ids[:3])
    assert set(np.unique(y)) == {0, 1, 2}
    # the impedance prior comes from the training demonstrations only
    dm2 = PerforationDataModule(store, ids[1:], [], ids[:1], RiskTaskSpec(), FrontEndParams())
    dm2.setup()
    assert dm2.front_end.k_bar != dm.front_end.k_bar
    Xt, yt, _, _ = dm.arrays("test")
    assert len(yt) == man.loc[ids[3], "perforation_index"]  # every test sample is evaluated


def test_datamodule_rejects_a_bad_perforation_index(small_store, tmp_path):
    import shutil

    import pandas as pd

    bad = tmp_path / "bad.h5"
    shutil.copy(small_store, bad)
    with h5py.File(bad, "r+") as h5:
        import json

        rows = json.loads(h5["manifest"][()])
        rows[0]["perforation_index"] = 10**9
        del h5["manifest"]
        h5["manifest"] = json.dumps(rows)
    store = open_store(bad)
    assert isinstance(store.manifest, pd.DataFrame)
    dm = PerforationDataModule(store, store.recording_ids[1:], [], store.recording_ids[:1], RiskTaskSpec(), FrontEndParams())
    with pytest.raises(DataValidationError) as err:
        dm.setup()
    assert err.value.field == "perforation_index" and err.value.recording == store.recording_ids[0]


def test_the_window_loader_keeps_its_batch_size_under_ddp(small_store):
    """Lightning's distributed sampler keeps the loader's batches (a ``batch_sampler`` it cannot rebuild: one window a step)."""
    store = open_store(small_store)
    ids = store.recording_ids
    dm = PerforationDataModule(store, ids[:3], [], ids[3:], RiskTaskSpec(train_step=4), FrontEndParams(), batch_size=64)
    dm.setup()
    assert len(dm.sets["train"]) > 2 * 64
    assert_distributed_batches_keep_their_size(dm.train_dataloader(), 64)
