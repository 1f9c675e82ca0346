"""The endovascular family's renderer, cases, expert planner, demonstration store and importer."""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest

from core.errors import DataValidationError
from datasets.endovascular.actions import PUSH
from datasets.endovascular.generate import demonstration_plan, simulate_store
from datasets.endovascular.importer import EndovascularImportConfig, import_endovascular
from datasets.endovascular.phantom import make_phantom
from datasets.endovascular.physics import GuidewireSim
from datasets.endovascular.planner import STYLES, ExpertPlanner
from datasets.endovascular.render import CENTRELINE_GREY, RenderConfig, View, frame_view, observe, raw_frame
from datasets.endovascular.scenario import CASES, make_scenario
from datasets.endovascular.schema import ENDOVASCULAR_SCHEMA
from datasets.store.reader import open_store


def test_observe_is_canny_contours_with_target_and_centre_line():
    ph = make_phantom("designed_1", 0)
    wire = np.stack([np.linspace(-10, 10, 12), np.zeros(12)], 1)
    cfg = RenderConfig(size=(64, 64))
    img = observe((ph, wire, ph.target), cfg, np.random.default_rng(0))
    assert img.shape == (64, 64) and img.dtype == np.uint8
    assert set(np.unique(img)) <= {0, CENTRELINE_GREY, 255}
    view = View(ph, 64, 64, cfg.margin_mm)
    # the centre line is drawn: a pixel halfway along it (away from walls and target) is grey or a contour
    mid = view.px(ph.route_centreline[len(ph.route_centreline) // 3])[0]
    assert img[mid[1], mid[0]] > 0
    # contours trace the lumen: the raw frame's lumen is darker than the field, the edges lie on its border
    raw = raw_frame((ph, wire, ph.target), cfg, np.random.default_rng(0))
    assert raw.shape == (256, 256)
    far = View(ph, 256, 256, cfg.margin_mm).px(np.array([ph.extent_mm[0] + 1.0, ph.extent_mm[3] - 1.0]))[0]
    centre = View(ph, 256, 256, cfg.margin_mm).px(ph.vessels[0].points[20])[0]
    assert int(raw[centre[1], centre[0]]) < int(raw[far[1], far[0]]) - 60
    # an independent reference: OpenCV's Canny of the same raw frame, max-pooled, is contained in the image
    edges = cv2.Canny(cv2.GaussianBlur(raw, (5, 5), 0), *cfg.canny).reshape(64, 4, 64, 4).max(axis=(1, 3))
    assert np.all(img[edges > 0] == 255)
    # the same rng seed renders the same image; another seed differs in the noise, hence the contours
    again = observe((ph, wire, ph.target), cfg, np.random.default_rng(0))
    assert np.array_equal(img, again)


def test_cases_start_towards_or_against_the_target_branch():
    ph = make_phantom("designed_1", 0)
    a = make_scenario(ph, "II(a)", np.random.default_rng(0), jitter_deg=0.0)
    b = make_scenario(ph, "II(b)", np.random.default_rng(0), jitter_deg=0.0)
    assert abs(a.start.rotation_deg - b.start.rotation_deg) == pytest.approx(180.0)
    c = make_scenario(ph, "II(c)", np.random.default_rng(0))
    assert c.start.wrong_branch in ph.wrong_turns()
    with pytest.raises(ValueError, match="medical"):
        make_scenario(ph, "I(a)", np.random.default_rng(0))
    with pytest.raises(ValueError, match="plaque"):
        make_scenario(make_phantom("medical", 0), "III(b)", np.random.default_rng(0))
    with pytest.raises(KeyError, match="unknown case"):
        make_scenario(ph, "IV", np.random.default_rng(0))


def test_case_ii_c_starts_in_the_wrong_branch():
    ph = make_phantom("designed_1", 0)
    sc = make_scenario(ph, "II(c)", np.random.default_rng(0))
    sim = GuidewireSim(ph, None, 0)
    sim.reset(sc.start)
    assert sim.in_wrong_branch() and sim.time_s == 0.0 and len(sim.force_history()) == 0


def test_expert_reaches_the_target_and_styles_are_named():
    assert len(STYLES) == 5
    ph = make_phantom("designed_1", 0)
    sc = make_scenario(ph, "II(b)", np.random.default_rng(0))
    sim = GuidewireSim(ph, None, 0)
    sim.reset(sc.start)
    planner = ExpertPlanner("steady", np.random.default_rng(0))
    acts = []
    while not sim.reached_target() and sim.time_s < 100:
        acts.append(planner.act(sim))
        sim.apply(acts[-1])
    assert sim.reached_target()
    assert acts.count(PUSH) > 40 and len(set(acts)) >= 2        # rotated to the branch, then pushed
    with pytest.raises(KeyError, match="style"):
        ExpertPlanner("reckless")


def test_demonstration_plan_spreads_cases_over_kinds_instances_and_styles():
    plan = demonstration_plan(["I(a)", "II(b)"], {"I": 4, "II": 6}, 2, list(STYLES))
    assert len(plan) == 10
    assert {(k, i) for c, k, i, _, _ in plan if c == "I(a)"} == {("medical", 0), ("medical", 1)}
    assert {k for c, k, _, _, _ in plan if c == "II(b)"} == {"designed_1", "designed_2", "designed_3"}
    assert len({s for *_, s, _ in plan}) == 5
    with pytest.raises(KeyError, match="unknown case"):
        demonstration_plan(["V"], {}, 1, ["steady"])


@pytest.mark.slow
def test_simulated_store_holds_consistent_demonstrations(tmp_path):
    plan = [("II(a)", "designed_1", 0, "steady", 0), ("III(b)", "medical", 0, "brisk", 0)]
    path = simulate_store(tmp_path / "e.h5", plan, {"render": {"size": [32, 32]}}, seed=0, time_limit_s=6.0, max_actions=30,
                          progress=False)
    store = open_store(path)
    man = store.manifest
    assert set(ENDOVASCULAR_SCHEMA.manifest_columns) <= set(man.columns)
    assert list(man["case"]) == ["II(a)", "III(b)"] and list(man["phantom"]) == ["designed_1-0", "medical-0p"]
    for rid in store.recording_ids:
        frames, act, t = store.read(rid, "frames"), store.read(rid, "action"), store.read(rid, "step_time_s")
        f, mode, ft = store.read(rid, "force"), store.read(rid, "force_mode"), store.read(rid, "force_time_s")
        assert frames.shape[1:] == (32, 32) and len(frames) == len(act) == len(t)
        assert np.all(np.diff(t) > 0) and t[0] == 0.0 and set(np.unique(act)) <= set(range(5))
        assert len(f) == len(mode) == len(ft) and set(np.unique(mode)) <= {0, 1}
        assert np.allclose(np.diff(ft), 1 / 90)
        row = man.set_index("recording_id").loc[rid]
        assert row["duration_s"] == pytest.approx(len(f) / 90, abs=1 / 90)     # 90 Hz samples span the robot time
        assert row["abnormal_fraction"] == pytest.approx(float(mode.mean()))
    # two simulation processes write the same store (same recordings, order and channels)
    two = open_store(simulate_store(tmp_path / "e2.h5", plan, {"render": {"size": [32, 32]}}, seed=0, time_limit_s=6.0,
                                    max_actions=30, progress=False, workers=2))
    assert two.recording_ids == store.recording_ids
    for rid in store.recording_ids:
        for ch in ("frames", "action", "force", "force_mode"):
            assert np.array_equal(two.read(rid, ch), store.read(rid, ch)), (rid, ch)


def _write_recording(root, rid, n_act=6, bad_mode=False, force_hz=90.0):
    d = root / rid
    (d / "frames").mkdir(parents=True)
    rng = np.random.default_rng(0)
    for k in range(n_act):
        img = np.full((48, 48, 3), 200, np.uint8)
        cv2.circle(img, (24, 24), 8 + k, (40, 40, 40), -1)
        cv2.imwrite(str(d / "frames" / f"{k:03d}.png"), img)
    pd.DataFrame({"time": np.arange(n_act) * 0.25, "action": ["push", 1, 2, "pull_rotate", 4, "push"][:n_act]}).to_csv(d / "actions.csv", index=False)
    t = np.arange(int(n_act * 0.25 * force_hz)) / force_hz
    mode = (t > 0.8).astype(int)
    if bad_mode:
        mode[3] = 2
    pd.DataFrame({"time": t, "force": 0.1 + 0.01 * rng.standard_normal(len(t)), "mode": mode}).to_csv(d / "force.csv", index=False)
    pd.DataFrame({"x_px": [2, 24, 40], "y_px": [46, 24, 6]}).to_csv(d / "centreline.csv", index=False)
    return {"recording_id": rid, "phantom": "lab-A", "phantom_kind": "medical", "phantom_index": 0, "case": "I(a)", "style": "S1",
            "frames": f"{rid}/frames", "actions": f"{rid}/actions.csv", "force": f"{rid}/force.csv",
            "target_x_px": 40, "target_y_px": 6, "target_radius_px": 4, "centreline": f"{rid}/centreline.csv"}


def test_importer_reads_frames_action_log_and_force(tmp_path):
    rows = [_write_recording(tmp_path, "r1")]
    pd.DataFrame(rows).to_csv(tmp_path / "index.csv", index=False)
    out = import_endovascular(tmp_path / "index.csv", tmp_path / "imp.h5", EndovascularImportConfig(frame_hw=(32, 32)))
    store = open_store(out)
    assert list(store.read("r1", "action")) == [0, 1, 2, 3, 4, 0]
    f = store.read("r1", "force")
    src = pd.read_csv(tmp_path / "r1" / "force.csv")
    assert np.allclose(f, src["force"].to_numpy(), atol=1e-6)
    assert list(store.read("r1", "force_mode")) == list(src["mode"])
    frames = store.read("r1", "frames")
    assert frames.shape == (6, 32, 32) and set(np.unique(frames)) <= {0, 128, 255}   # Canny contours, the centre line at 128
    assert (frames == 128).any() and (frames == 255).any()
    assert store.manifest.iloc[0]["case"] == "I(a)"
    assert store.manifest.iloc[0]["abnormal_fraction"] == pytest.approx(src["mode"].mean())   # the validation strata


def test_importer_preprocessing_is_the_simulators(tmp_path):
    """A simulated raw camera frame imported with its phantom's target and centre line (in its pixels)
    gives exactly the frame the simulator's preprocessing stores: Canny at raw_scale x the stored size,
    the centre line and target drawn, max-pooled (not Canny at the stored size)."""
    from datasets.endovascular.phantom import make_phantom
    from datasets.endovascular.render import RenderConfig, View, preprocess, raw_frame

    ph = make_phantom("medical", 0, 0)
    cfg = RenderConfig.from_config({"view": "full", "size": [32, 32], "raw_scale": 4})
    wire = np.stack([np.linspace(-5, 20, 12), np.zeros(12)], 1) + ph.route_centreline[0]
    raw = raw_frame((ph, wire, ph.target), cfg)
    expected = preprocess(raw, ph, ph.target, cfg)
    d = tmp_path / "sim"
    (d / "frames").mkdir(parents=True)
    cv2.imwrite(str(d / "frames" / "000.png"), raw)
    view = View(ph, *raw.shape, cfg.margin_mm)
    line = view.px(ph.route_centreline)
    pd.DataFrame({"x_px": line[:, 0], "y_px": line[:, 1]}).to_csv(d / "centreline.csv", index=False)
    pd.DataFrame({"time": [0.0], "action": [0]}).to_csv(d / "actions.csv", index=False)
    pd.DataFrame({"time": np.arange(90) / 90, "force": np.zeros(90), "mode": np.zeros(90, int)}).to_csv(d / "force.csv", index=False)
    tx, ty = view.px(ph.target)[0]
    pd.DataFrame([{"recording_id": "sim", "phantom": "medical-0", "phantom_kind": "medical", "phantom_index": 0, "case": "I(a)",
                   "style": "steady", "frames": "sim/frames", "actions": "sim/actions.csv", "force": "sim/force.csv",
                   "target_x_px": tx, "target_y_px": ty, "target_radius_px": cfg.target_radius_mm * view.scale,
                   "centreline": "sim/centreline.csv"}]).to_csv(tmp_path / "index.csv", index=False)
    out = open_store(import_endovascular(tmp_path / "index.csv", tmp_path / "imp.h5",
                                         EndovascularImportConfig(frame_hw=(32, 32), canny=tuple(cfg.canny), raw_scale=4)))
    got = out.read("sim", "frames")[0]
    assert np.array_equal(got, expected)
    # Canny at the stored size (the former importer) keeps far fewer contour pixels than the network was trained on
    small = cv2.Canny(cv2.GaussianBlur(cv2.resize(raw, (32, 32), interpolation=cv2.INTER_AREA), (3, 3), 0), *cfg.canny)
    assert (small == 255).sum() < 0.8 * (expected == 255).sum()


def test_importer_refuses_a_recording_without_target_or_centre_line(tmp_path):
    row = _write_recording(tmp_path, "r1")
    for col in ("target_radius_px", "centreline"):
        pd.DataFrame([{k: v for k, v in row.items() if k != col}]).to_csv(tmp_path / "index.csv", index=False)
        with pytest.raises(DataValidationError, match=f"no '{col}'") as e:
            import_endovascular(tmp_path / "index.csv", tmp_path / "imp.h5", EndovascularImportConfig(frame_hw=(32, 32)))
        assert e.value.recording == "r1" and e.value.field == col and not (tmp_path / "imp.h5").exists()
    grey = open_store(import_endovascular(tmp_path / "index.csv", tmp_path / "grey.h5",
                                          EndovascularImportConfig(frame_hw=(32, 32), preprocess="grey")))
    assert grey.read("r1", "frames").shape == (6, 32, 32)      # grey frames need no geometry


def test_importer_resamples_a_steady_force_log_and_refuses_an_irregular_one(tmp_path):
    row = _write_recording(tmp_path, "r1", force_hz=120.0)
    pd.DataFrame([row]).to_csv(tmp_path / "index.csv", index=False)
    store = open_store(import_endovascular(tmp_path / "index.csv", tmp_path / "imp.h5", EndovascularImportConfig(frame_hw=(32, 32))))
    src = pd.read_csv(tmp_path / "r1" / "force.csv")
    t = store.read("r1", "force_time_s")
    assert np.allclose(np.diff(t), 1 / 90) and t[0] == src["time"].iloc[0]
    assert np.allclose(store.read("r1", "force"), np.interp(t, src["time"], src["force"]), atol=1e-6)
    last = np.searchsorted(src["time"].to_numpy(), t + 1e-12, side="right") - 1
    assert np.array_equal(store.read("r1", "force_mode"), src["mode"].to_numpy()[last])
    src.loc[40:, "time"] += 0.2                                  # a 0.2 s gap in the log
    src.to_csv(tmp_path / "r1" / "force.csv", index=False)
    with pytest.raises(DataValidationError, match="irregular force timing") as e:
        import_endovascular(tmp_path / "index.csv", tmp_path / "imp2.h5", EndovascularImportConfig(frame_hw=(32, 32)))
    assert e.value.field == "time" and "force.csv" in str(e.value)


def test_importer_refuses_bad_mode_labels_naming_the_file(tmp_path):
    rows = [_write_recording(tmp_path, "r1", bad_mode=True)]
    pd.DataFrame(rows).to_csv(tmp_path / "index.csv", index=False)
    with pytest.raises(DataValidationError, match="force.csv"):
        import_endovascular(tmp_path / "index.csv", tmp_path / "imp.h5", EndovascularImportConfig())
    assert not (tmp_path / "imp.h5").exists()


def test_all_cases_are_known():
    assert CASES == ("I(a)", "I(b)", "II(a)", "II(b)", "II(c)", "III(a)", "III(b)")


def test_tip_view_is_centred_at_the_tip_and_shows_its_orientation():
    """The tip view (render.view: tip): a tip_view_mm square centred at the wire's tip; the tip's
    orientation at a fixed tip position changes the image; the target outside the crop is a border
    marker on the side of the target."""
    ph = make_phantom("designed_1", 0)
    cfg = RenderConfig(size=(64, 64), view="tip", tip_view_mm=24.0, noise_sd=0.0)
    tip = ph.vessels[0].points[20]
    d = ph.vessels[0].points[21] - ph.vessels[0].points[19]
    d = d / np.linalg.norm(d)

    def wire(bend_deg: float) -> np.ndarray:
        """A straight shaft along d, then a 3 mm J tip bent by bend_deg, ending exactly at ``tip``."""
        r = np.deg2rad(bend_deg)
        j = np.array([[np.cos(r), -np.sin(r)], [np.sin(r), np.cos(r)]]) @ d
        hinge = tip - 3.0 * j
        return np.vstack([hinge - np.linspace(30.0, 1.0, 12)[:, None] * d, hinge + np.linspace(0.0, 3.0, 4)[:, None] * j])

    w_left, w_right = np.asarray(wire(50.0)), np.asarray(wire(-50.0))
    assert np.allclose(w_left[-1], tip) and np.allclose(w_right[-1], tip)
    # the view: centred at the tip within one raw pixel, at 64 / 24 px per mm
    raw = raw_frame((ph, w_left, ph.target), cfg, np.random.default_rng(0))
    assert raw.shape == (256, 256)
    view = frame_view(ph, w_left[-1], 256, 256, cfg)
    assert view.scale == pytest.approx(256 / 24.0)
    assert np.abs(view.px(w_left[-1])[0] - 128).max() <= 1
    # the tip itself is the darkest (the wire) at the crop centre; the raw frame's corner is not the wire
    assert int(raw[126:131, 126:131].min()) < 80
    left = observe((ph, w_left, ph.target), cfg, np.random.default_rng(0))
    right = observe((ph, w_right, ph.target), cfg, np.random.default_rng(0))
    assert left.shape == (64, 64) and set(np.unique(left)) <= {0, CENTRELINE_GREY, 255}
    # the J tip's bend is seen: mirrored bends differ in many pixels (the full-phantom view barely)
    full = RenderConfig(size=(64, 64), view="full", noise_sd=0.0)
    diff_tip = int((left != right).sum())
    diff_full = int((observe((ph, w_left, ph.target), full) != observe((ph, w_right, ph.target), full)).sum())
    assert diff_tip >= 15 and diff_tip > 3 * max(diff_full, 1)
    # the target lies outside the crop: a filled marker on the border towards it
    assert not view.contains(ph.target)
    to_target = view.px(ph.target)[0] - 128.0
    edge = np.argwhere(left == 255)
    side = edge[(np.abs(edge[:, 1] - 31.5) > 28) | (np.abs(edge[:, 0] - 31.5) > 28)]
    assert len(side) > 0
    # an independent reference for the border point: the ray from the centre towards the target leaves the square there
    t = 1.0 / np.abs(to_target / 128.0).max()
    hit = 128.0 + 0.94 * t * to_target
    assert np.min(np.hypot(side[:, 1] * 4 + 2 - hit[0], side[:, 0] * 4 + 2 - hit[1])) < 12
    with pytest.raises(ValueError, match="view"):
        RenderConfig(view="zoom")
