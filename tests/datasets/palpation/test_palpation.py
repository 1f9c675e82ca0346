"""Palpation family: tissue and sensor physics, multi-clock store, Fourier resampling, protocols
(balanced k-fold, leave one tissue out, variants), backbones and the feature cache, the network's
ablation variants, statistics against independent computations, the importer."""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pytest
import torch
from scipy import stats
from sklearn.metrics import r2_score

from core.errors import DataValidationError
from datasets.palpation.datamodule import InputSpec, PalpationDataModule
from datasets.palpation.generate import recording_plan, simulate_store
from datasets.palpation.resample import common_length, fourier_resample
from datasets.palpation.sequences import FeatureCache, SequenceSpec, load_sequence
from datasets.palpation.simulator import simulate_recording
from datasets.palpation.tissue import TISSUES, contact_force_N, tissue_field
from datasets.store.reader import open_store
from models.palpation.net import PalpationNet
from pipelines.families.palpation.adapter import cell_metrics
from pipelines.protocols import balanced_kfold, build_folds, leave_one_group_out
from pipelines.statistics import paired_vs_reference, rm_anova


def test_tissue_fields_follow_table1():
    for name, spec in TISSUES.items():
        f = tissue_field(name)
        g = f.grid_mm
        uu, vv = np.meshgrid(g, g)
        inside = f.modulus_kpa[uu**2 + vv**2 <= 55.0**2]
        assert spec.e_min <= inside.min() and inside.max() <= spec.e_max
        assert abs(inside.mean() - spec.e_mean) < 0.35 * spec.e_sd + 10
    # Eq. 1: E = (F / A) / (dl / L)  ->  F = E A dl / L at small strain
    assert contact_force_N(100.0, 0.2) == pytest.approx(100e3 * np.pi * 5.5**2 * 1e-6 * 0.01 * (1 + 0.8 * 0.01), rel=1e-9)
    assert contact_force_N(100.0, -1.0) == 0.0


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    plan = recording_plan(["O1", "O2"], 2)
    return open_store(simulate_store(tmp_path_factory.mktemp("palp") / "p.h5", plan, 4.0, 32, seed=1, progress=False))


def test_recording_streams_and_physics():
    ch, meta = simulate_recording("T250", "right", "O3", 5.0, 7)
    assert len(ch["time"]) == 5000 and len(ch["imu_time"]) == 2500 and len(ch["frame_time"]) == 150
    fz = ch["force"][:, 2]
    assert fz.max() > 2.0 and (fz < 0.1).mean() > 0.2  # presses and no-contact phases
    acc = ch["imu_right"][:, :3]
    assert np.linalg.norm(acc, axis=1).mean() == pytest.approx(9.81, rel=0.1)  # gravity dominates the accelerometer
    assert np.abs(ch["imu_left"][:, 3:6]).mean() < np.abs(ch["imu_right"][:, 3:6]).mean()  # right task: left held still
    again, _ = simulate_recording("T250", "right", "O3", 5.0, 7)
    np.testing.assert_array_equal(again["frames"], ch["frames"])


def test_store_keeps_three_clocks(store):
    rid = store.recording_ids[0]
    assert store.read(rid, "frames").shape[1:] == (32, 32, 3)
    assert len(store.read(rid, "imu_time")) == len(store.read(rid, "imu_left")) != len(store.read(rid, "time"))


def test_fourier_resampling_against_a_sine():
    t = np.arange(3000) / 1000.0
    x = np.sin(2 * np.pi * 1.0 * t)[:, None]  # periodic over the window: the Fourier method is exact
    y = fourier_resample(x, t, 3.0, 18)
    np.testing.assert_allclose(y[:, 0], np.sin(2 * np.pi * 1.0 * np.arange(18) / 6.0), atol=1e-5)
    with pytest.raises(DataValidationError, match="differ by"):
        common_length({"force": 60.0, "frames": 58.0}, 6.0, 0.5, "f.h5", "rec")
    assert common_length({"force": 60.0, "frames": 59.8}, 6.0, 0.5, "f.h5", "rec") == (358, 59.8)


def test_sequence_has_360_points_per_minute(store):
    seq = load_sequence(store, store.recording_ids[0], SequenceSpec(6.0))
    assert seq.targets.shape == (24, 1) and seq.imu.shape == (24, 18) and seq.frames.shape == (24, 3, 32, 32)


def test_balanced_folds_and_leave_one_tissue_out(store):
    man = store.manifest
    folds = balanced_kfold(man, ["task", "tissue", "operator"], n_splits=4, seed=3)
    tests = [r for f in folds for r in f.test]
    assert sorted(tests) == sorted(man["recording_id"])
    sizes = [len(f.test) for f in folds]
    assert max(sizes) - min(sizes) <= 1
    for col in ("task", "tissue", "operator"):
        counts = [man.set_index("recording_id").loc[list(f.test), col].value_counts() for f in folds]
        spread = pd.concat(counts, axis=1).fillna(0)
        assert (spread.max(axis=1) - spread.min(axis=1)).max() <= 2, col
    loto = leave_one_group_out(man, "tissue", val_fraction=0.2, seed=0)
    assert len(loto) == 4
    tissue = man.set_index("recording_id")["tissue"]
    for f in loto:
        out = set(tissue.loc[list(f.test)])
        assert len(out) == 1
        assert not out & set(tissue.loc[list(f.train) + list(f.val)])  # nothing of the left-out tissue in training
        assert len(f.test) == (tissue == out.pop()).sum()


def test_variants_protocol_repeats_the_base_folds(store):
    cfg = {"name": "variants", "base": {"name": "balanced_kfold", "balance_cols": ["task", "tissue"], "n_splits": 3},
           "variants": {"all": {}, "no_video": {"overrides": ["model.inputs.video=false"]},
                        "loto": {"protocol": {"name": "leave_one_group_out", "group_col": "tissue"}}}}
    folds = build_folds(store.manifest, cfg, seed=0)
    names = [f.name for f in folds]
    assert names[:3] == ["all/fold0", "all/fold1", "all/fold2"] and names[-1] == "loto/out_T270"
    assert [f.test for f in folds[:3]] == [f.test for f in folds[3:6]]
    assert folds[3].overrides == ("model.inputs.video=false",) and folds[3].variant == "no_video"


def test_network_is_built_without_the_removed_input():
    full = PalpationNet(64, 18, True, "bilstm", 8, 16, 1)
    no_video = PalpationNet(0, 18, True, "lstm", 8, 16, 1)
    assert no_video.video is None and full.video is not None
    assert sum(p.numel() for p in no_video.parameters()) < sum(p.numel() for p in full.parameters())
    x = full(torch.randn(2, 10, 64), torch.randn(2, 10, 18), torch.randn(2))
    assert x.shape == (2, 10, 1)
    assert PalpationNet(64, 0, False, "none", 8, 16, 3)(torch.randn(2, 10, 64), None, None).shape == (2, 10, 3)
    with pytest.raises(ValueError):  # every input removed (the modulus alone is a valid subset: tests/datasets/palpation/test_palpation_kinematics.py)
        PalpationNet(0, 0, False)
    # the BiLSTM sees the future, the LSTM does not
    lstm = PalpationNet(4, 0, False, "lstm", 4, 4, 1).eval()
    a, b = torch.randn(1, 10, 4), torch.randn(1, 10, 4)
    b[:, :5] = a[:, :5]
    assert torch.allclose(lstm(a, None, None)[:, :5], lstm(b, None, None)[:, :5])


def test_feature_cache_encodes_once(store, tmp_path):
    spec = SequenceSpec(6.0)
    seqs = [load_sequence(store, r, spec) for r in store.recording_ids[:2]]
    cache = FeatureCache(tmp_path, "resnet18", "none", 32, store, 6.0)
    first = cache.fill(seqs, progress=False)
    again = FeatureCache(tmp_path, "resnet18", "none", 32, store, 6.0)
    second = again.fill(seqs, progress=False)
    assert cache.misses == 2 and again.misses == 0 and again.hits == 2
    np.testing.assert_array_equal(first[seqs[0].rec_id], second[seqs[0].rec_id])
    assert first[seqs[0].rec_id].shape == (24, 512)


def test_encoding_features_leaves_the_training_random_stream_as_a_warm_cache_does(store, tmp_path):
    """A cold cache builds the backbone (random initial weights) to encode; the global RNG after the
    fill is the same as after a fill that found every feature cached, so a fresh clone trains as a warm
    checkout does (the palpation tables were 0.622 vs 0.624 R² before)."""
    spec = SequenceSpec(6.0)
    seqs = [load_sequence(store, r, spec) for r in store.recording_ids[:1]]
    # the default backbone: ImageNet weights loaded over a randomly initialised network (weights=none forks by itself)
    torch.manual_seed(0)
    FeatureCache(tmp_path, "efficientnet_lite0", "imagenet", 128, store, 6.0).fill(seqs, progress=False)   # cold: encodes
    after_cold = torch.rand(3)
    torch.manual_seed(0)
    warm = FeatureCache(tmp_path, "efficientnet_lite0", "imagenet", 128, store, 6.0)
    warm.fill(seqs, progress=False)
    assert warm.misses == 0
    torch.testing.assert_close(torch.rand(3), after_cold, rtol=0, atol=0)


def test_feature_cache_fills_shared_with_another_process(store, tmp_path):
    """A recording whose lock another filler holds is not encoded here: it is read once the other has
    written it, the rest are encoded (no recording encoded twice, the same features as one filler)."""
    import threading

    spec = SequenceSpec(6.0)
    seqs = [load_sequence(store, r, spec) for r in store.recording_ids[:3]]
    other = FeatureCache(tmp_path / "shared", "resnet18", "none", 32, store, 6.0)
    mine = FeatureCache(tmp_path / "shared", "resnet18", "none", 32, store, 6.0)
    result = {}
    with other._claim(seqs[0].rec_id) as held:
        assert held
        worker = threading.Thread(target=lambda: result.update(mine.fill(seqs, progress=False)))
        worker.start()
        while not all(mine.path(s.rec_id).exists() for s in seqs[1:]):
            worker.join(0.05)
        other.features(seqs[0])                    # the other filler writes its recording, then lets go
    worker.join(30)
    assert not worker.is_alive() and mine.misses == 2 and other.misses == 1
    alone = FeatureCache(tmp_path / "alone", "resnet18", "none", 32, store, 6.0).fill(seqs, progress=False)
    for s in seqs:
        np.testing.assert_array_equal(result[s.rec_id], alone[s.rec_id])


def test_a_cold_cache_filled_by_helper_processes_holds_the_same_bytes(store, tmp_path):
    """workers=2 forks a helper that claims recordings as another filler would: every recording is
    encoded once (by this process or the helper), and the files are byte-identical to one filler's."""
    spec = SequenceSpec(6.0)
    seqs = [load_sequence(store, r, spec) for r in store.recording_ids[:4]]
    two = FeatureCache(tmp_path / "two", "resnet18", "none", 32, store, 6.0)
    together = two.fill(seqs, progress=False, workers=2)
    alone = FeatureCache(tmp_path / "one", "resnet18", "none", 32, store, 6.0)
    single = alone.fill(seqs, progress=False)
    assert alone.misses == 4 and 0 < two.misses < 4          # the helper encoded some of them
    for s in seqs:
        assert two.path(s.rec_id).read_bytes() == alone.path(s.rec_id).read_bytes()
        np.testing.assert_array_equal(together[s.rec_id], single[s.rec_id])


def test_a_failing_helper_leaves_its_recordings_to_this_process(store, tmp_path, monkeypatch, caplog):
    spec = SequenceSpec(6.0)
    seqs = [load_sequence(store, r, spec) for r in store.recording_ids[:3]]
    cache = FeatureCache(tmp_path, "resnet18", "none", 32, store, 6.0)
    monkeypatch.setattr(FeatureCache, "_helper", lambda self, todo: os._exit(3))   # dies before encoding anything
    with caplog.at_level("WARNING"):
        out = cache.fill(seqs, progress=False, workers=2)
    assert cache.misses == 3 and set(out) == {s.rec_id for s in seqs}
    assert "exit codes [3]" in caplog.text


@pytest.mark.slow
def test_datamodule_refuses_an_absent_input(store, tmp_path):
    import json
    import shutil

    import h5py

    path = tmp_path / "no_imu.h5"
    shutil.copy(store.path, path)
    with h5py.File(path, "r+") as h5:
        rows = json.loads(h5["manifest"][()])
        for r in rows:
            r["has_imu"] = False
            r["youngs_modulus_kpa"] = float("nan")
            for ch in ("imu_time", "imu_left", "imu_right"):
                del h5["recordings"][r["recording_id"]][ch]
        del h5["manifest"]
        h5["manifest"] = json.dumps(rows)
    s = open_store(path)
    ids = s.recording_ids
    dm = PalpationDataModule(s, ids[2:], [], ids[:2], SequenceSpec(), InputSpec(video=False, imu=True, modulus=False), "resnet18", "none", 32,
                             str(tmp_path / "cache"))
    with pytest.raises(DataValidationError, match="needs IMU"):
        dm.setup()
    dm = PalpationDataModule(s, ids[2:], [], ids[:2], SequenceSpec(), InputSpec(video=True, imu=False, modulus=False), "resnet18", "none", 32,
                             str(tmp_path / "cache"), progress=False)
    dm.setup()
    assert dm.video_dim == 512 and dm.items[ids[0]]["imu"] is None


def test_cell_metrics_against_sklearn():
    rng = np.random.default_rng(0)
    y = rng.normal(size=200)
    p = y + rng.normal(0, 0.3, 200)
    t = pd.DataFrame({"fz_true": y, "fz_pred": p, "task": ["right"] * 100 + ["left"] * 100, "tissue": "T120"})
    m = cell_metrics(t, ["fz"])
    assert m["r2_fz"] == pytest.approx(r2_score(y, p))
    assert m["rmse_fz.left.T120"] == pytest.approx(np.sqrt(np.mean((y[100:] - p[100:]) ** 2)))


def test_statistics_against_independent_computation():
    rng = np.random.default_rng(1)
    rows = []
    for fold in range(5):
        base = rng.normal(1.0, 0.1)
        for v, shift in (("best", 0.0), ("worse", 0.3), ("same", 0.01)):
            rows.append({"fold": fold, "variant": v, "value": base + shift + rng.normal(0, 0.02)})
    df = pd.DataFrame(rows)
    F, p = rm_anova(df)
    # one-way repeated-measures ANOVA by hand
    w = df.pivot(index="fold", columns="variant", values="value").to_numpy()
    n, k = w.shape
    grand = w.mean()
    ss_cond = n * ((w.mean(0) - grand) ** 2).sum()
    ss_subj = k * ((w.mean(1) - grand) ** 2).sum()
    ss_err = ((w - grand) ** 2).sum() - ss_cond - ss_subj
    F_ref = (ss_cond / (k - 1)) / (ss_err / ((n - 1) * (k - 1)))
    assert F == pytest.approx(F_ref, rel=1e-9) and p == pytest.approx(stats.f.sf(F_ref, k - 1, (n - 1) * (k - 1)), rel=1e-9)
    cmp = paired_vs_reference(df, "best")
    wide = df.pivot(index="fold", columns="variant", values="value")
    assert cmp["worse"].p == pytest.approx(min(1.0, 2 * stats.ttest_rel(wide["worse"], wide["best"]).pvalue))
    assert cmp["worse"].p < 0.05 and cmp["same"].p > cmp["worse"].p


def test_importer_video_folder_csvs_and_errors(tmp_path):
    import cv2

    from datasets.palpation.importer import PalpationImportConfig, import_palpation

    ch, _ = simulate_recording("T120", "left", "O1", 3.0, 2, frame_size=40)
    rec = tmp_path / "rec1"
    rec.mkdir()
    writer = cv2.VideoWriter(str(rec / "video.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (40, 40))
    for f in ch["frames"]:
        writer.write(f[..., ::-1].copy())
    writer.release()
    frames_dir = tmp_path / "rec2_frames"
    frames_dir.mkdir()
    for i, f in enumerate(ch["frames"][::3]):  # 10 Hz frames, aligned by timestamps
        cv2.imwrite(str(frames_dir / f"{i:04d}.png"), f[..., ::-1].copy())
    (tmp_path / "rec2_times.csv").write_text("\n".join(f"{t:.4f}" for t in ch["frame_time"][::3]) + "\n")
    force = pd.DataFrame({"time": ch["time"], "fx": ch["force"][:, 0], "fy": ch["force"][:, 1], "fz": ch["force"][:, 2]})
    force.to_csv(rec / "force.csv", index=False)
    (tmp_path / "fz_only.csv").write_text("\n".join(f"{v:.5f}" for v in ch["force"][:, 2]) + "\n")
    imu = pd.DataFrame(np.concatenate([ch["imu_left"], ch["imu_right"]], axis=1),
                       columns=[f"{s}_{c}" for s in ("left", "right") for c in ("ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz")])
    imu.insert(0, "time", ch["imu_time"])
    imu.to_csv(rec / "imu.csv", index=False)
    index = pd.DataFrame([
        {"recording_id": "r1", "operator": "O1", "tissue": "T120", "task": "left", "youngs_modulus_kpa": "122", "video": "rec1/video.avi",
         "frame_times": "", "imu": "rec1/imu.csv", "force": "rec1/force.csv"},
        {"recording_id": "r2", "operator": "O2", "tissue": "T120", "task": "left", "youngs_modulus_kpa": "", "video": "rec2_frames",
         "frame_times": "rec2_times.csv", "imu": "", "force": "fz_only.csv"},
    ])
    index.to_csv(tmp_path / "index.csv", index=False)
    s = open_store(import_palpation(tmp_path / "index.csv", tmp_path / "store.h5", PalpationImportConfig(frame_size=32)))
    man = s.manifest.set_index("recording_id")
    assert man.loc["r1", "force_axes"] == 3 and man.loc["r2", "force_axes"] == 1 and not man.loc["r2", "has_imu"]
    assert np.isnan(man.loc["r2", "youngs_modulus_kpa"]) and s.read("r1", "frames").shape[1:] == (32, 32, 3)
    assert len(s.read("r2", "frames")) == 30 and s.read("r2", "frame_time")[-1] == pytest.approx(ch["frame_time"][::3][-1], abs=1e-3)
    # a model variant that needs what r2 lacks refuses; Fx on a one-axis recording refuses
    with pytest.raises(DataValidationError, match="one force axis"):
        load_sequence(s, "r2", SequenceSpec(outputs=("fx", "fy", "fz")))
    # unreadable video and unequal durations are clear errors; nothing is written
    (tmp_path / "bad.avi").write_bytes(b"not a video")
    bad = index.iloc[:1].assign(video="bad.avi")
    bad.to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(DataValidationError, match="video") as err:
        import_palpation(tmp_path / "bad.csv", tmp_path / "bad.h5", PalpationImportConfig())
    assert err.value.recording == "r1" and not (tmp_path / "bad.h5").exists()
    short = index.iloc[:1].assign(force="short.csv")
    force.iloc[:1000].to_csv(tmp_path / "short.csv", index=False)
    short.to_csv(tmp_path / "short_index.csv", index=False)
    with pytest.raises(DataValidationError, match="durations differ"):
        import_palpation(tmp_path / "short_index.csv", tmp_path / "s.h5", PalpationImportConfig())
