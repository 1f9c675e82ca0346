"""The suture family's data: the pull's physics against hand-computed values, the renderer's
dependence on skin, condition and view, the simulated store, the datamodule (normalisation by the
rig, augmentation on training frames only, causal windows), the unseen-view protocol and the importer."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np
import pandas as pd
import pytest
import torch

from core.errors import DataValidationError
from datasets.store.reader import open_store
from datasets.suture.augment import AugmentSpec, preprocess
from datasets.suture.datamodule import POSITION_DIM, FeatureWindows, Rig, SutureDataModule, causal_windows, position_inputs
from datasets.suture.generate import sequence_plan, simulate_store
from datasets.suture.importer import SutureImportConfig, import_suture
from datasets.suture.physics import draw_pull, simulate_pull, tension_at
from datasets.suture.render import SutureRenderer, Viewing
from pipelines.protocols import build_folds


@pytest.fixture(scope="module")
def smoke_suture(tmp_path_factory):
    plan = sequence_plan(["Skin1", "Skin2"], [1, 2], [75, 60, 45], [1.0, 3.0], 1, [90, 65, 30], [1.0, 2.0, 3.0], 1)
    return simulate_store(tmp_path_factory.mktemp("suture") / "suture.h5", plan, (24, 32), 5.0, seed=0, progress=False)


def _pull(modulus=387.23, condition=1, **kw):
    p = draw_pull(modulus, condition, 3.0, np.random.default_rng(0))
    return dataclasses.replace(p, **kw)


def test_tension_follows_slack_and_series_stiffness_by_hand():
    p = _pull(slack_mm=3.0, thread_length_mm=50.0)
    k_skin = 3.0 * 0.38723 * 2.0                      # SKIN_GEOMETRY * E (N/mm^2) * thickness
    k_thread = 8000.0 * np.pi * 0.05**2 / 50.0        # E A / L of silk 5-0
    k = 1 / (1 / k_skin + 1 / k_thread)
    assert float(tension_at(p, 2.9)) == 0.0           # still slack
    assert float(tension_at(p, 5.0)) == pytest.approx(k * 2.0 * (1 + 2.0 / 4.0), rel=1e-9)
    # condition 2: the apposed edges stiffen the skin 3.5 x and the knot's slip adds slack as tension rises
    p2 = _pull(condition=2, slack_mm=3.0, thread_length_mm=50.0, knot_slip_mm=1.0, knot_friction_n=0.5)
    assert p2.skin_stiffness == pytest.approx(3.5 * k_skin)
    t = float(tension_at(p2, 6.0, iterations=200))
    x = 6.0 - 3.0 - 1.0 * (1 - np.exp(-t / 0.5))
    assert t == pytest.approx(p2.stiffness * x * (1 + x / 4.0), rel=1e-6)


def test_the_operator_ramps_to_the_target_and_softer_skin_deforms_more():
    rng = np.random.default_rng(3)
    for modulus in (387.23, 68.26):
        for cond in (1, 2):
            p = draw_pull(modulus, cond, 2.0, rng)
            pull = simulate_pull(p, rng)
            assert 5.0 <= pull.t[-1] + 1 / 240 <= 10.0 + 1e-9
            assert pull.tension_n[-1] == pytest.approx(2.0, abs=0.15)
            assert pull.tension_n[: int(0.4 * 240)].max() < 0.2      # the ramp starts from zero
    same = {"slack_mm": 4.0, "thread_length_mm": 50.0, "stiffness_guess": 1.0, "gain": 3.0}
    soft, stiff = simulate_pull(_pull(68.26, **same), np.random.default_rng(1)), simulate_pull(_pull(387.23, **same), np.random.default_rng(1))
    assert soft.skin_mm[-1] > 4 * stiff.skin_mm[-1]                  # E ratio 5.7
    end = simulate_pull(_pull(68.26, 2, **same), np.random.default_rng(1))
    assert end.skin_mm[-1] < soft.skin_mm[-1] / 3                    # end of a stitch: slight deformation


def test_tension_is_not_a_function_of_tool_travel_alone():
    rng = np.random.default_rng(5)
    travel_at_1n = []
    for _ in range(6):
        pull = simulate_pull(draw_pull(387.23, 1, 3.0, rng), rng)
        travel_at_1n.append(pull.travel_mm[np.argmax(pull.tension_n > 1.0)])
    assert np.ptp(travel_at_1n) > 1.5  # mm: slack and thread length differ between sequences


def test_image_change_depends_on_skin_condition_and_view():
    def change(modulus, skin, cond, view):
        p = _pull(modulus, cond, stitch_mm=(0.0, 0.0))
        r = SutureRenderer(p, skin, dataclasses.replace(Viewing.draw(view, np.random.default_rng(0)), noise_levels=0.0), 48, 64, texture_seed=1)
        tool = np.array([-15.0, 0.0, 8.0])
        a = r.frame(0.0, tool, 0.0, np.random.default_rng(0)).astype(float)
        b = r.frame(p.target_n / p.skin_stiffness, tool, 0.0, np.random.default_rng(0)).astype(float)
        return np.abs(a - b).mean()

    assert change(68.26, "Skin2", 1, 90) > 2 * change(387.23, "Skin1", 1, 90)
    assert change(68.26, "Skin2", 1, 90) > 2 * change(68.26, "Skin2", 2, 90)
    assert change(68.26, "Skin2", 1, 90) != pytest.approx(change(68.26, "Skin2", 1, 30), rel=0.05)


@pytest.mark.slow
def test_store_frames_jpeg_and_manifest(smoke_suture):
    store = open_store(smoke_suture)
    assert store.frame_encoding == "jpeg95"
    man = store.manifest
    assert len(man) == 2 * 2 * (3 * 2 + 3)
    assert set(man["view_deg"]) == {75, 60, 45, 90, 65, 30} and man["view_deg"].dtype.kind == "i"
    rid = man["recording_id"].iloc[0]
    n = store.shape(rid, "frames")[0]
    assert store.shape(rid, "frames")[1:] == (24, 32, 3) and len(store.read(rid, "force")) == n == len(store.read(rid, "tool_pos"))
    assert np.all(np.diff(store.read(rid, "time")) > 0)


def test_unseen_view_protocol_tests_only_unseen_views_and_validates_on_training_views(smoke_suture):
    from tests.conftest import compose_cfg

    cfg = compose_cfg("train", ["experiment=suture_table1"])
    man = open_store(smoke_suture).manifest.set_index("recording_id")
    (fold,) = build_folds(man.reset_index(), dict(cfg.protocol), 0)
    assert set(man.loc[list(fold.test), "view_deg"]) == {90, 65, 30}
    assert set(man.loc[list(fold.train) + list(fold.val), "view_deg"]) == {75, 60, 45}
    assert fold.val and not set(fold.val) & set(fold.train)
    assert not set(man.loc[list(fold.val), "sequence"]) & set(man.loc[list(fold.train), "sequence"])
    lovo = build_folds(man.reset_index(), {"name": "leave_one_group_out", "group_col": "view_deg", "val_fraction": 0.2}, 0)
    assert len(lovo) == 6 and all(len(set(man.loc[list(f.test), "view_deg"])) == 1 for f in lovo)


def test_datamodule_normalises_by_the_rig_and_augments_training_frames_only(smoke_suture):
    store = open_store(smoke_suture)
    ids = store.recording_ids
    rig = Rig((300.0, -100.0, 50.0), 200.0)
    dm = SutureDataModule(store, ids[:4], ids[4:6], ids[6:8], rig, (24, 32), batch_size=5, frames_per_epoch=7)
    dm.setup()
    raw = store.read(ids[6], "tool_pos")
    np.testing.assert_allclose(dm.arrays("test")["pos"][: len(raw)], (raw - np.array([300.0, -100.0, 50.0])) / 200.0, rtol=1e-6)
    test_batch = next(iter(dm.predict_dataloader()))
    again = next(iter(dm.predict_dataloader()))
    frames = torch.from_numpy(np.concatenate([store.read(r, "frames") for r in ids[6:8]])[: len(test_batch["y"])])
    torch.testing.assert_close(test_batch["image"], (frames.permute(0, 3, 1, 2).float() / 255.0 - 0.5) * 2.0)
    torch.testing.assert_close(test_batch["image"], again["image"])
    train = list(dm.train_dataloader())
    assert sum(len(b["y"]) for b in train) == 7                      # frames_per_epoch
    img = train[0]["image"]
    assert img.min() >= -1.0 and img.max() <= 1.0
    i = train[0]["rec"][0].item(), train[0]["step"][0].item()
    plain = preprocess(torch.from_numpy(store.read(dm.all_ids[i[0]], "frames", [i[1]])), (24, 32))
    assert not torch.allclose(img[0], plain[0])                      # augmented


@pytest.mark.slow
def test_augmentations_follow_the_papers_ranges():
    torch.manual_seed(0)
    x = torch.full((1, 16, 16, 3), 128, dtype=torch.uint8)
    grey = torch.stack([preprocess(x, (16, 16), AugmentSpec(crop_area=(1.0, 1.0), crop_ratio=(1.0, 1.0), saturation=(1, 1), contrast=(1, 1), hue=0.0))
                        for _ in range(200)])
    shift = grey.mean((1, 2, 3, 4)) / 2.0 - (128 / 255 - 0.5)   # [-1, 1] -> brightness delta in [0, 1] units
    assert shift.abs().max() <= 0.125 + 1e-3 and shift.max() > 0.1 and shift.min() < -0.1


def test_causal_windows_by_hand():
    np.testing.assert_array_equal(causal_windows(4, 3), [[0, 0, 0], [0, 0, 1], [0, 1, 2], [1, 2, 3]])


def test_position_inputs_add_the_displacement_since_each_sequences_grasp_by_hand():
    pos = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 2], [5, 5, 5], [6, 5, 4]], np.float32)
    x = position_inputs(pos, np.array([7, 7, 7, 2, 2]))
    assert x.shape == (5, POSITION_DIM)
    np.testing.assert_array_equal(x[:, :3], pos)
    np.testing.assert_array_equal(x[:, 3:], [[0, 0, 0], [1, 0, 0], [3, 0, 2], [0, 0, 0], [1, 0, -1]])


def test_feature_window_stats_balance_the_position_block_against_the_features():
    # 24 features and two sequences: the position inputs' SD is divided by sqrt(24 / 6) = 2, so that
    # standardised, the 6 position inputs carry as much variance as the 24 features together
    rng = np.random.default_rng(0)
    f = rng.normal(3.0, 2.0, (10, 24)).astype(np.float32)
    pos = rng.normal(0.0, 0.1, (10, 3)).astype(np.float32)
    rec = np.r_[np.zeros(4), np.ones(6)]
    base = type("Base", (), {"ids": {"train": ["a", "b"]}, "splits": {"train": type("D", (), {"pos": pos, "rec": rec})()}})()
    fw = FeatureWindows(base, encoder=None, window=4, feature_cache={"train": f})
    mean, sd = fw.stats()
    p = position_inputs(pos, rec)
    floor = 0.1 * np.sqrt(np.mean(f.std(0) ** 2))
    np.testing.assert_allclose(mean, np.r_[f.mean(0), p.mean(0)], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(sd[:24], np.sqrt(f.std(0) ** 2 + floor**2), rtol=1e-4)
    np.testing.assert_allclose(sd[24:], p.std(0) / 2.0, rtol=1e-5)
    z = (np.c_[f, p] - mean) / sd
    assert np.isclose((z[:, 24:] ** 2).mean(0).sum(), 24.0, rtol=1e-4)   # position block variance = 6 x 4


def _write_raw(tmp, n=12, rate=30.0, bad_pose=False):
    (tmp / "s1").mkdir()
    for i in range(n):
        img = np.zeros((60, 80, 3), np.uint8)
        img[..., 2] = 10 * i                                        # BGR on disk: red grows
        cv2.imwrite(str(tmp / "s1" / f"f{i:03d}.png"), img)
    t = np.arange(0, n / rate + 0.1, 0.01)
    pd.DataFrame({"time": t, "force": 2.0 * t}).to_csv(tmp / "s1_force.csv", index=False)
    tp = t if not bad_pose else t[: len(t) // 3]
    pd.DataFrame({"time": tp, "x": 400 + tp, "y": -50 + 0 * tp, "z": 90 + 2 * tp}).to_csv(tmp / "s1_pose.csv", index=False)
    pd.DataFrame([{"recording_id": "rec1", "skin": "Skin2", "condition": 1, "view_deg": 65, "video": "s1", "force": "s1_force.csv",
                   "pose": "s1_pose.csv", "target_n": 2.0}]).to_csv(tmp / "index.csv", index=False)
    return tmp / "index.csv"


def test_importer_aligns_force_and_pose_on_the_frame_clock(tmp_path):
    index = _write_raw(tmp_path)
    cfg = SutureImportConfig(frame_hw=(30, 40), video_rate_hz=30.0)
    store = open_store(import_suture(index, tmp_path / "lab.h5", cfg))
    t = np.arange(12) / 30.0
    np.testing.assert_allclose(store.read("rec1", "force"), 2.0 * t, atol=1e-5)
    np.testing.assert_allclose(store.read("rec1", "tool_pos"), np.stack([400 + t, -50 + 0 * t, 90 + 2 * t], 1), atol=1e-4)
    frames = store.read("rec1", "frames")
    assert frames.shape == (12, 30, 40, 3) and abs(int(frames[5, ..., 0].mean()) - 50) <= 3   # RGB, JPEG within a few levels
    row = store.manifest.iloc[0]
    assert row["sequence"] == "rec1" and row["youngs_modulus_kpa"] == pytest.approx(68.26) and row["view_deg"] == 65


def test_importer_refuses_a_pose_stream_shorter_than_the_video(tmp_path):
    index = _write_raw(tmp_path, bad_pose=True)
    with pytest.raises(DataValidationError, match="pose covers"):
        import_suture(index, tmp_path / "lab.h5", SutureImportConfig(frame_hw=(30, 40), video_rate_hz=30.0))
    assert not (tmp_path / "lab.h5").exists()


def test_position_only_windows_hold_the_position_inputs_alone(smoke_suture):
    # the position-only LSTM baseline: no encoder, windows of the 6 position inputs (standardised on training frames)
    from models.suture.module import WindowForceModule

    store = open_store(smoke_suture)
    ids = store.recording_ids
    dm = SutureDataModule(store, ids[:4], ids[4:6], ids[6:8], Rig(), (24, 32))
    fw = FeatureWindows(dm, None, window=5, batch_size=8, position_only=True)
    fw.setup()
    assert fw.feature_dim == 0 and fw.features("test").shape == (len(dm.arrays("test")["y"]), 0)
    tr = dm.splits["train"]
    p = position_inputs(tr.pos, tr.rec)
    mean, sd = fw.stats()
    np.testing.assert_allclose(mean, p.mean(0), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(sd, p.std(0), rtol=1e-5)
    batch = next(iter(fw.predict_dataloader()))
    te = dm.splits["test"]
    pt = position_inputs(te.pos, te.rec)
    np.testing.assert_allclose(batch["frames"].numpy()[batch["index"].numpy()[:, -1]], pt[:8], rtol=1e-6)   # last step: the frame itself
    np.testing.assert_allclose(batch["frames"].numpy()[batch["index"].numpy()[:, 0]], pt[[max(0, i - 4) for i in range(8)]], rtol=1e-6)
    net = WindowForceModule(0, True, (8,), (4,))
    net.set_feature_stats(mean, sd)
    assert net(batch["frames"], batch["index"]).shape == (8,)


def test_importer_converts_frame_times_to_seconds_from_the_first_frame(tmp_path):
    # frame timestamps in ms on a wall clock (uneven steps), force / pose in ms on their own clocks: every
    # stream is timed from its first sample, so force at frame k is 2 x (frame time k - frame time 0) in s
    index = _write_raw(tmp_path)
    for name in ("s1_force.csv", "s1_pose.csv"):
        d = pd.read_csv(tmp_path / name)
        d["time"] = 5_000.0 + 1000.0 * d["time"]
        d.to_csv(tmp_path / name, index=False)
    ft_ms = 1_765_000_000_000.0 + np.cumsum(np.r_[0.0, np.full(11, 33.0) + np.arange(11) % 2])   # 33 / 34 ms steps
    pd.DataFrame({"t": ft_ms}).to_csv(tmp_path / "s1_times.csv", index=False, header=False)
    idx = pd.read_csv(index)
    idx["frame_times"] = "s1_times.csv"
    idx.to_csv(index, index=False)
    store = open_store(import_suture(index, tmp_path / "lab.h5", SutureImportConfig(frame_hw=(30, 40), time_format="ms")))
    t = (ft_ms - ft_ms[0]) / 1000.0
    np.testing.assert_allclose(store.read("rec1", "time"), t, atol=1e-6)
    np.testing.assert_allclose(store.read("rec1", "force"), 2.0 * t, atol=1e-4)
    np.testing.assert_allclose(store.read("rec1", "tool_pos")[:, 2], 90 + 2 * t, atol=1e-4)
    # a frame clock that runs backwards is refused, naming the file
    pd.DataFrame({"t": ft_ms[::-1]}).to_csv(tmp_path / "s1_times.csv", index=False, header=False)
    with pytest.raises(DataValidationError, match="s1_times.csv"):
        import_suture(index, tmp_path / "lab2.h5", SutureImportConfig(frame_hw=(30, 40), time_format="ms"))


def test_frames_are_read_lazily_with_a_bounded_cache_and_batches_unchanged(smoke_suture):
    # batches from the per-batch reads equal the frames decoded up front (the old all-in-RAM path), for the
    # eval loader and for the augmented training loader under the same seed; the cache never exceeds its budget
    from datasets.suture.frame_cache import FrameCache

    store = open_store(smoke_suture)
    ids = store.recording_ids
    eager = {r: store.read(r, "frames") for r in ids[:6]}
    one = eager[ids[0]][0].nbytes
    dm = SutureDataModule(store, ids[:4], ids[4:5], ids[5:6], Rig(), (24, 32), batch_size=5, frames_per_epoch=40,
                          frame_cache_mb=7.5 * one / 2**20)
    dm.setup()
    assert not hasattr(dm.sequences[ids[0]], "frames")
    d = dm.splits["test"]
    for b in dm.predict_dataloader():
        want = np.stack([eager[d.rid[k]][d.step[k]] for k in range(len(d.rid))])[: len(b["y"])]
        torch.testing.assert_close(b["image"], preprocess(torch.from_numpy(want), (24, 32)))
        break
    assert dm.frames.nbytes <= 7.5 * one and len(dm.frames._frames) == 7
    torch.manual_seed(5)
    lazy = [b["image"] for b in dm.train_dataloader()]
    in_ram = SutureDataModule(store, ids[:4], ids[4:5], ids[5:6], Rig(), (24, 32), batch_size=5, frames_per_epoch=40)
    in_ram.setup()
    in_ram.frames = type("InRam", (), {"get": lambda self, rids, steps: np.stack([eager[r][s] for r, s in zip(rids, steps, strict=True)])})()
    torch.manual_seed(5)
    ref = [b["image"] for b in in_ram.train_dataloader()]
    assert len(lazy) == len(ref) == 8
    for x, y in zip(lazy, ref, strict=True):
        torch.testing.assert_close(x, y, rtol=0, atol=0)
    assert dm.frames.nbytes <= 7.5 * one
    cache = FrameCache(store, 0)
    np.testing.assert_array_equal(cache.get([ids[1], ids[0], ids[1]], [3, 0, 1]), np.stack([eager[ids[1]][3], eager[ids[0]][0], eager[ids[1]][1]]))
    assert cache.nbytes == 0 and cache.decoded == 3
    with pytest.raises(ValueError, match="budget"):
        FrameCache(store, -1)


def test_a_blind_test_set_redraws_only_the_test_sequences(tmp_path):
    plan = sequence_plan(["Skin2"], [1], [75, 45], [1.0], 1, [90, 30], [2.0], 1)
    a = open_store(simulate_store(tmp_path / "a.h5", plan, (12, 16), 4.0, seed=0, progress=False))
    b = open_store(simulate_store(tmp_path / "b.h5", plan, (12, 16), 4.0, seed=0, progress=False, test_seed=7, test_views=(90, 30)))
    assert a.recording_ids == b.recording_ids
    for rid in a.recording_ids:
        same = np.array_equal(a.read(rid, "force"), b.read(rid, "force")) and np.array_equal(a.read(rid, "frames"), b.read(rid, "frames"))
        assert same == ("-v75-" in rid or "-v45-" in rid), rid       # training views identical, test views fresh
    with pytest.raises(ValueError, match="test_views"):
        simulate_store(tmp_path / "c.h5", plan, (12, 16), 4.0, test_seed=7)


def test_sequence_plan_refuses_more_test_targets_per_cell_than_targets():
    from datasets.suture.generate import sequence_plan
    with pytest.raises(ValueError, match="test_targets_per_cell = 4 must be 0..3"):
        sequence_plan(["Skin1"], [1], [75], [1.0], 1, [90], [1.0, 2.0, 3.0], 4)
    assert len(sequence_plan(["Skin1"], [1], [75], [1.0], 1, [90], [1.0, 2.0, 3.0], 3)) == 1 + 3
    assert len(sequence_plan(["Skin1"], [1], [75], [1.0], 1, [90], [1.0], 0)) == 1          # no test sequences (benchmarks)


def test_preprocess_is_the_plain_formula_bit_for_bit():
    """The in-place, contiguous preprocessing equals (frames / 255 - 0.5) * 2 on the permuted frames exactly,
    resized or not, and leaves the caller's frames untouched."""
    frames = torch.from_numpy(np.random.default_rng(0).integers(0, 256, (4, 24, 32, 3), dtype=np.uint8))
    before = frames.clone()
    ref = (frames.permute(0, 3, 1, 2).float() / 255.0 - 0.5) * 2.0
    assert torch.equal(preprocess(frames, (24, 32)), ref)
    small = torch.nn.functional.interpolate(frames.permute(0, 3, 1, 2).float() / 255.0, size=(12, 16), mode="bilinear",
                                            align_corners=False, antialias=True)
    assert torch.equal(preprocess(frames, (12, 16)), (small - 0.5) * 2.0)
    assert torch.equal(frames, before)
