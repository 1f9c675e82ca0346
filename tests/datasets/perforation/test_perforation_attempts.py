"""Perforation import of multi-attempt recordings (issue 22, items 1-3): attempt segmentation from a
quantised jaw signal, detection per attempt with ``choose: last``, declared attempts from the file
name, the release tolerance in quantisation steps, force saturation (refuse / mark / exclude), the
``attempt`` store channel and the per-attempt import report. Every file is written by the test."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
import pytest

from core.errors import DataValidationError
from datasets.perforation.attempts import AttemptSegmentation, Saturation, quantisation_step, saturation_runs, segment_attempts
from datasets.perforation.importer import DropDetection, PerforationImportConfig, attempt_report_path, detect_events, import_demonstrations
from datasets.perforation.schema import PERFORATION_SCHEMA
from datasets.store.reader import open_store
from datasets.store.writer import StoreWriter

FS = 1000.0
Q = 0.25   # deg: one count of the jaw encoder


def jaw_recording(n_cycles: int, tissue: bool = True, cut: bool = False, slips=(), seed: int = 0, end_pressed: bool = False,
                  wiggle_after: bool = False, peaks: dict[int, float] | None = None, clip_N: float | None = None):
    """A grasper's squeeze cycles at 1 kHz: per cycle the jaws close by 7-8 deg (the angle falls from
    40 deg, logged in counts of 0.25 deg) in 0.2-0.3 s, hold, open in 20 ms and rest; tissue contact
    from 3 deg of closure with a force of up to 4-6 N (``peaks``: cycle -> peak N). ``slips``: cycles
    in which the tissue slips during the hold (the force falls by 60 % within 5 ms while the jaws
    hold: a tear-like drop of an ordinary attempt). ``cut``: the final cycle closes slowly and cuts
    through at 80 % of its contact travel (the force falls to 0.1 N within 4 ms while the jaws keep
    closing; the jaws spring back by one count for 15 ms). ``end_pressed``: the log stops 120 ms
    after the cut. ``wiggle_after``: a last cycle that touches nothing. ``clip_N``: the sensor clips
    there (identical values). Returns time (s), force (N), angle (deg), the true first sample after
    the tear (or None)."""
    rng = np.random.default_rng(seed)
    c_parts, f_parts, true, start = [], [], None, 0
    for k in range(n_cycles):
        final = k == n_cycles - 1
        amp = rng.uniform(7.0, 8.0)
        n_close = int(rng.uniform(450, 550) if (final and cut) else rng.uniform(200, 300))
        close = np.linspace(0, amp, n_close, endpoint=False)
        hold = np.full(int(rng.uniform(50, 80)), amp)
        c = np.concatenate([close, hold, np.linspace(amp, 0, 20, endpoint=False), np.zeros(int(rng.uniform(100, 150)))])
        peak = (peaks or {}).get(k, rng.uniform(4.0, 6.0))
        f = peak * np.clip((c - 3.0) / (amp - 3.0), 0, None) ** 1.5 if tissue else np.zeros_like(c)
        shift = np.zeros_like(c)
        if k in slips:
            i = n_close + 10
            f[i + 1:i + 6] = np.linspace(f[i], 0.4 * f[i], 6)[1:]
            f[i + 6:n_close + len(hold)] = 0.4 * f[i]
        if cut and final:
            i = int(np.searchsorted(close, 3.0 + 0.8 * (amp - 3.0)))
            true = start + i + 1
            f[i + 1:i + 5] = np.linspace(f[i], 0.1, 5)[1:]
            f[i + 5:] = np.minimum(f[i + 5:], 0.1)
            shift[i + 1:i + 16] = Q
            if end_pressed:
                c, f, shift = c[:i + 120], f[:i + 120], shift[:i + 120]
        c_parts.append(c - shift)
        f_parts.append(f)
        start += len(c)
    if wiggle_after:
        w = np.concatenate([np.linspace(0, 7.5, 200), np.linspace(7.5, 0, 50), np.zeros(100)])
        c_parts.append(w)
        f_parts.append(np.zeros_like(w))
    c, f = np.concatenate(c_parts), np.concatenate(f_parts)
    f = f + rng.normal(0, 0.03, len(f))
    if clip_N is not None:
        f = np.minimum(f, clip_N)
    return np.arange(len(f)) / FS, f, np.round((40.0 - c) / Q) * Q, true


def write_log(path, t, f, angle):
    """A logger's text: blank-separated, time in ms, force in N, jaw angle in deg."""
    lines = ["t_ms  F_N  jaw_deg"] + [f"{1000 * ti:.1f}  {fi:.4f}  {ai:.2f}" for ti, fi, ai in zip(t, f, angle, strict=True)]
    path.write_text("\n".join(lines) + "\n")
    return path


LAB = {"columns": {"time": "t_ms", "force": "F_N", "depth": "jaw_deg"}, "delimiter": "whitespace", "time_format": "ms",
       "depth_unit": "deg", "filename_pattern": r"(?P<operator>[^_]+)_(?P<demonstration>\d+)_(?P<condition>[a-z]+)",
       "detection": {"advance_sign": -1}}


def cfg(**kw) -> PerforationImportConfig:
    base = {**LAB, **kw}
    base["detection"] = {**LAB["detection"], **kw.get("detection", {})}
    return PerforationImportConfig.from_config(base)


def manifest(path) -> pd.DataFrame:
    return open_store(path).manifest.set_index("recording_id")


# name: (cycles, tissue, cut, slips, end_pressed); condition in the file name is metadata only (not the declared field)
LAB_SET = {
    "L1_01_cut": (12, True, True, (3,), False),
    "L1_02_cut": (20, True, True, (), True),
    "L1_03_cut": (9, True, True, (), False),
    "L1_04_cut": (25, True, True, (6,), False),
    "L1_05_intact": (9, True, False, (4,), False),
    "L1_06_intact": (14, True, False, (2, 10), False),
    "L1_07_notissue": (15, False, False, (), False),
    "L1_08_notissue": (10, False, False, (), False),
}


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """The issue's recording set as text logs: {recording id: (cycles, true tear index or None)}, folder."""
    d = tmp_path_factory.mktemp("lab")
    truth = {}
    for i, (name, (n, tissue, cut, slips, pressed)) in enumerate(LAB_SET.items()):
        t, f, a, true = jaw_recording(n, tissue, cut, slips, seed=i, end_pressed=pressed)
        write_log(d / f"{name}.txt", t, f, a)
        op, demo, cond = name.split("_")
        truth[f"{op}-D0{demo}-{cond}"] = (n, true)
    return truth, d


@pytest.mark.slow
def test_lab_set_event_free_never_perforated_and_cuts_in_the_final_attempt(lab, caplog):
    """What issue 22 asks to show: from the raw text with documented options only (the jaw angle's
    sign), no event-free recording is marked perforated and every cut-through has its event in the
    final attempt; the slips of ordinary attempts are reported, not taken."""
    truth, d = lab
    with caplog.at_level(logging.WARNING, logger="datasets.perforation.importer"):
        out = import_demonstrations(str(d / "*.txt"), d / "lab.h5", cfg())
    man = manifest(out)
    for rid, (n, true) in truth.items():
        row = man.loc[rid]
        assert row["n_attempts"] == n, rid
        if true is None:
            assert not row["perforated"] and row["perforation_source"] == "none_detected" and pd.isna(row["perforation_attempt"]), rid
        else:
            assert row["perforated"] and row["perforation_source"] == "detected" and row["perforation_attempt"] == n, rid
            assert abs(int(row["perforation_index"]) - true) <= 3, rid
    assert (man["depth_step"] == Q).all() and (man["release_tolerance"] == 3 * Q).all()   # 3 steps > 2 % of the 8 deg range
    assert man.loc["L1-D006-intact", "events_elsewhere"] == 2 and "attempt 3" in man.loc["L1-D006-intact", "detection_warning"]
    assert "L1_05_intact.txt" in caplog.text and "outside the final attempt (9 of 9) not taken" in caplog.text
    # the store's attempt channel and the per-attempt import report
    store = open_store(out)
    ids = store.read("L1-D003-cut", "attempt")
    assert ids.dtype == np.int32 and ids[0] == 1 and ids[-1] == 9 and (np.diff(ids) >= 0).all() and set(np.unique(ids)) == set(range(1, 10))
    assert ids[int(man.loc["L1-D003-cut", "perforation_index"])] == 9
    report = pd.read_csv(attempt_report_path(out))
    assert len(report) == sum(n for n, _ in truth.values())
    assert list(report.columns[:6]) == ["recording_id", "attempt", "start_index", "end_index", "start_s", "end_s"]
    events = report[report["event"]]
    assert sorted(events["recording_id"]) == sorted(r for r, (_, true) in truth.items() if true is not None)
    assert (events["final"]).all() and (events["tears"] >= 1).all()
    per_rec = report.groupby("recording_id")
    assert (per_rec["start_index"].min() == 0).all() and (per_rec["end_index"].max() == man["n_samples"].reindex(per_rec.size().index)).all()
    free = report[report["recording_id"] == "L1-D007-notissue"]
    assert (free["tears"] == 0).all() and (free["releases"] == 0).all() and (free["peak_force_N"] < 0.5).all()


def test_lab_set_with_the_former_detection_reproduces_the_issue(lab):
    """The former importer (one attempt, the largest drop, a tolerance of 2 % of the range) on the
    same files: event-free recordings marked perforated (their slips) and cut-throughs missed, since
    one count of the jaws springing back (0.25 deg > 2 % of 8 deg) makes the cut a release."""
    truth, d = lab
    old = cfg(attempts={"segment": False}, detection={"choose": "largest", "retract_steps": 0})
    man = manifest(import_demonstrations(str(d / "*.txt"), d / "old.h5", old))
    assert set(man.index[man["perforated"]]) & {"L1-D005-intact", "L1-D006-intact"} == {"L1-D005-intact", "L1-D006-intact"}
    missed = [r for r, (_, true) in truth.items() if true is not None and not (man.loc[r, "perforated"] and abs(man.loc[r, "perforation_index"] - true) <= 3)]
    assert len(missed) == 4 and (man["release_tolerance"] < Q).all()


def test_declared_attempts_from_a_file_name_field(tmp_path):
    """``attempt_field`` (default event_attempt) names the attempt that cuts through (1-based,
    negative from the end, last) or none; every other attempt is event-free by declaration."""
    pattern = r"(?P<operator>[^_]+)_(?P<demonstration>\d+)_a(?P<event_attempt>-?\w+)"
    t, f, a, true = jaw_recording(12, cut=True, slips=(3,), seed=1)
    for name in ("L2_01_a12", "L2_02_a-1", "L2_03_alast", "L2_04_a4", "L2_05_anone", "L2_06_a30", "L2_07_a2", "L2_08_aoften"):
        write_log(tmp_path / f"{name}.txt", t, f, a)
    c = cfg(filename_pattern=pattern)
    man = manifest(import_demonstrations([tmp_path / f"L2_0{i}_*.txt" for i in (1, 2, 3, 4, 5)], tmp_path / "s.h5", c))
    for rid in ("L2-D001-12", "L2-D002--1", "L2-D003-last"):
        assert man.loc[rid, "perforation_attempt"] == 12 and abs(man.loc[rid, "perforation_index"] - true) <= 3
    assert man.loc["L2-D004-4", "perforation_attempt"] == 4 and man.loc["L2-D004-4", "events_elsewhere"] == 1   # the lab says: attempt 4
    assert "declared by event_attempt" in man.loc["L2-D004-4", "perforation_reason"]
    assert man.loc["L2-D005-none", "perforation_source"] == "none_declared" and not man.loc["L2-D005-none", "perforated"]
    # with choose=largest a declared 'last' still restricts the choice to the final attempt
    man = manifest(import_demonstrations([tmp_path / "L2_03_alast.txt"], tmp_path / "l.h5", cfg(filename_pattern=pattern, detection={"choose": "largest"})))
    assert man.iloc[0]["perforation_attempt"] == 12
    with pytest.raises(DataValidationError, match=r"event_attempt = '30' but the recording has 12 attempt\(s\)") as err:
        import_demonstrations([tmp_path / "L2_06_a30.txt"], tmp_path / "x.h5", c)
    assert err.value.field == "event_attempt" and "L2_06_a30.txt" in str(err.value) and err.value.recording == "L2-D006-30"
    with pytest.raises(DataValidationError, match=r"no perforation found \(declared in event_attempt\).*in attempt 2 of 12") as err:
        import_demonstrations([tmp_path / "L2_07_a2.txt"], tmp_path / "y.h5", c)
    assert "L2_07_a2.txt" in str(err.value) and not (tmp_path / "y.h5").exists()
    with pytest.raises(DataValidationError, match=r"event_attempt = 'often' is neither an attempt number"):
        import_demonstrations([tmp_path / "L2_08_aoften.txt"], tmp_path / "z.h5", c)
    both = r"(?P<operator>[^_]+)_(?P<demonstration>\d+)_a(?P<event_attempt>-?\w+)_(?P<perforated>[a-z]+)"
    write_log(tmp_path / "L3_01_anone_cut.txt", t, f, a)
    with pytest.raises(DataValidationError, match=r"declared with an event \(perforated = 'cut'\) but event_attempt says no attempt"):
        import_demonstrations([tmp_path / "L3_01_anone_cut.txt"], tmp_path / "w.h5", cfg(filename_pattern=both))


def test_final_attempt_is_the_last_loaded_one(tmp_path):
    """A cycle after the cut that touches nothing is an attempt of the report but not the final one."""
    t, f, a, true = jaw_recording(10, cut=True, seed=3, wiggle_after=True)
    out = import_demonstrations([write_log(tmp_path / "L4_01_cut.txt", t, f, a)], tmp_path / "s.h5", cfg())
    row = manifest(out).iloc[0]
    assert row["n_attempts"] == 11 and row["perforation_attempt"] == 10 and abs(row["perforation_index"] - true) <= 3
    report = pd.read_csv(attempt_report_path(out))
    assert report.loc[report["final"], "attempt"].tolist() == [10] and report.iloc[-1]["peak_force_N"] < 0.5


def test_quantisation_step_is_estimated_from_the_data():
    t, f, a, _ = jaw_recording(4, seed=0)
    assert quantisation_step(a) == pytest.approx(Q)
    counts = np.round(a / Q).astype(int)
    assert quantisation_step(counts * 0.1) == pytest.approx(0.1)   # a scale factor's rounding does not split levels
    smooth = np.linspace(0, 5, 3000) + np.random.default_rng(0).normal(0, 0.01, 3000)
    assert quantisation_step(np.round(smooth, 3)) == pytest.approx(0.001, rel=0.01)   # a continuous signal written with 3 decimals
    assert quantisation_step(np.linspace(0, 1, 1001) ** 2) < 1e-3 and quantisation_step(np.full(10, 2.0)) == 0.0


def test_release_tolerance_in_steps_or_physical_units():
    """A cut whose jaws spring back by one count: a release at the former 2 % of the range, a tear
    at the default floor of 3 steps; ``retract_tolerance`` sets it in the signal's unit (floored)."""
    t, f, a, true = jaw_recording(3, cut=True, seed=5)

    def cut_is_tear(**det):
        events = detect_events(f, a, FS, DropDetection(advance_sign=-1, **det))
        (e,) = [e for e in events if abs(e.index - true) <= 3]
        return not e.release, e.retraction

    assert cut_is_tear() == (True, pytest.approx(Q))
    assert cut_is_tear(retract_steps=0)[0] is False                          # 2 % of about 8 deg = 0.16 deg < one count
    assert cut_is_tear(retract_steps=0, retract_tolerance=0.1)[0] is False
    assert cut_is_tear(retract_steps=0, retract_tolerance=0.5)[0] is True    # physical units
    assert cut_is_tear(retract_steps=3, retract_tolerance=0.1)[0] is True    # never below the floor of 3 steps
    # the releases (jaws opening by 7-8 deg) stay releases at every tolerance
    assert sum(e.release for e in detect_events(f, a, FS, DropDetection(advance_sign=-1, retract_tolerance=2.0))) == 2
    with pytest.raises(ValueError, match="retract_steps and retract_tolerance must be >= 0"):
        DropDetection(retract_steps=-1)


def test_segmentation_thresholds():
    t, f, a, _ = jaw_recording(6, seed=2)
    x = -a
    seg = AttemptSegmentation()
    bounds, h = segment_attempts(a, seg, advance_sign=-1, step=Q)
    assert len(bounds) == 6 and bounds[0][0] == 0 and bounds[-1][1] == len(a) and h == pytest.approx(0.25 * np.ptp(x))
    assert all(e == s2 for (_, e), (s2, _) in zip(bounds[:-1], bounds[1:], strict=True))
    # every boundary lies in the rest between two cycles (jaws open)
    assert all(a[s] == 40.0 for s, _ in bounds[1:])
    # a hold that flickers by one count is one attempt; a sign error sees the 7 rests (before, between and after) as the attempts
    flicker = a.copy()
    flicker[::7] -= Q
    assert len(segment_attempts(flicker, seg, advance_sign=-1, step=Q)[0]) == 6
    assert len(segment_attempts(a, seg, advance_sign=1, step=Q)[0]) == 7
    # thresholds: an excursion beyond the cycles' travel finds none; segment false keeps one attempt
    assert segment_attempts(a, AttemptSegmentation(min_excursion_abs=20.0), -1, Q)[0] == [(0, len(a))]
    assert segment_attempts(a, AttemptSegmentation(segment=False), -1, Q)[0] == [(0, len(a))]
    assert segment_attempts(a, AttemptSegmentation(min_steps=40), -1, Q)[1] == pytest.approx(10.0)   # floored at 40 steps
    # a recording that starts pressed, or stops pressed, has its cut-off attempt counted
    assert a[200] < 36 and a[-181] < 36
    assert len(segment_attempts(a[200:], seg, -1, Q)[0]) == 6 and len(segment_attempts(a[:-180], seg, -1, Q)[0]) == 6
    # one monotone push: one attempt
    assert segment_attempts(np.linspace(0, 5, 500), seg, 1, 0.0)[0] == [(0, 500)]
    with pytest.raises(ValueError, match="min_excursion must be in"):
        AttemptSegmentation(min_excursion=0)


def test_saturation_runs():
    f = np.array([0, 1, 5, 5, 5, 5, 5, 2, 5, 1, 5, 5, 5, 5, 5, 5, 0], dtype=float)
    runs, level = saturation_runs(f, 1000.0, Saturation(min_run_ms=5))
    assert runs == [(2, 7), (10, 16)] and level == 5.0
    assert saturation_runs(f, 1000.0, Saturation(min_run_ms=6))[0] == [(10, 16)]
    assert saturation_runs(f, 1000.0, Saturation(level_N=10.0))[0] == []           # the sensor's range above the data
    assert saturation_runs(f + 0.01 * (np.arange(17) % 2), 1000.0, Saturation(tolerance_N=0.02))[0] == [(2, 7), (10, 16)]
    with pytest.raises(ValueError, match="action must be one of refuse, mark, exclude"):
        Saturation(action="drop")


def test_saturation_refuse_mark_exclude(tmp_path, caplog):
    """A sensor clipping at 6 N in attempt 4 (its peak 7.5 N); the cut of attempt 10 below the range."""
    peaks = {k: 4.5 for k in range(10)} | {3: 7.5}
    t, f, a, true = jaw_recording(10, cut=True, seed=4, peaks=peaks, clip_N=6.0)
    path = write_log(tmp_path / "L5_01_cut.txt", t, f, a)
    with pytest.raises(DataValidationError, match=r"force clips at 6 N \(saturation\): 1 run\(s\).*in attempt\(s\) \[4\]") as err:
        import_demonstrations([path], tmp_path / "r.h5", cfg(saturation={"action": "refuse"}))
    assert err.value.field == "F_N" and err.value.recording == "L5-D001-cut" and "L5_01_cut.txt" in str(err.value)
    assert not (tmp_path / "r.h5").exists() and not attempt_report_path(tmp_path / "r.h5").exists()
    with caplog.at_level(logging.WARNING, logger="datasets.perforation.importer"):
        marked = import_demonstrations([path], tmp_path / "m.h5", cfg())   # mark: the default
    row = manifest(marked).iloc[0]
    assert "force clips at 6 N" in caplog.text and row["saturation_action"] == "mark" and row["saturation_level_N"] == 6.0
    assert row["saturated_samples"] > 20 and row["saturated_share"] == pytest.approx(row["saturated_samples"] / row["n_samples"], abs=1e-6)
    assert row["saturated_ranges"].endswith(" s") and row["excluded_attempts"] == "" and not row["f_p_clipped"]
    assert row["perforation_attempt"] == 10 and abs(row["perforation_index"] - true) <= 3
    assert (open_store(marked).read("L5-D001-cut", "attempt") > 0).all()
    report = pd.read_csv(attempt_report_path(marked))
    assert report.loc[report["saturated_samples"] > 0, "attempt"].tolist() == [4] and not report["excluded"].any()

    excluded = import_demonstrations([path], tmp_path / "e.h5", cfg(saturation={"action": "exclude"}))
    row = manifest(excluded).iloc[0]
    ids = open_store(excluded).read("L5-D001-cut", "attempt")
    assert row["saturation_action"] == "exclude" and row["excluded_attempts"] == "4" and row["perforated"]
    assert set(np.unique(ids)) == {1, 2, 3, -4, 5, 6, 7, 8, 9, 10}
    assert pd.read_csv(attempt_report_path(excluded)).set_index("attempt").loc[4, "excluded"]
    # a configured range above the data: nothing clips
    assert manifest(import_demonstrations([path], tmp_path / "n.h5", cfg(saturation={"level_N": 15.0}))).iloc[0]["saturated_samples"] == 0

    # the cut attempt itself clipped before its tear: f_p unknown
    t, f, a, true = jaw_recording(6, cut=True, seed=6, peaks={5: 9.0}, clip_N=6.0)
    clipped = write_log(tmp_path / "L5_02_cut.txt", t, f, a)
    with pytest.raises(DataValidationError, match=r"attempt 6, the one that perforates, clips before its tear"):
        import_demonstrations([clipped], tmp_path / "x.h5", cfg(saturation={"action": "exclude"}))
    row = manifest(import_demonstrations([clipped], tmp_path / "y.h5", cfg())).iloc[0]
    assert row["f_p_clipped"] and row["f_p"] == pytest.approx(6.0, abs=0.05) and row["perforation_attempt"] == 6


def test_excluded_attempts_give_no_fold_samples(tmp_path):
    """The datamodule skips the samples of excluded attempts (negative attempt ids) in training,
    evaluation and the front-end fit; a store without exclusions keeps every sample."""
    from datasets.perforation.datamodule import PerforationDataModule, RiskTaskSpec
    from datasets.perforation.frontend import FrontEndParams

    for i in range(3):
        peaks = {k: 4.5 for k in range(8)} | {2: 7.5}
        t, f, a, _ = jaw_recording(8, cut=True, seed=10 + i, peaks=peaks, clip_N=6.0)
        write_log(tmp_path / f"L6_0{i + 1}_cut.txt", t, f, a)
    stores = {k: open_store(import_demonstrations(str(tmp_path / "*.txt"), tmp_path / f"{k}.h5", cfg(saturation={"action": k})))
              for k in ("mark", "exclude")}
    ids = stores["mark"].recording_ids
    arrays = {}
    for k, store in stores.items():
        dm = PerforationDataModule(store, ids[:2], [], ids[2:], RiskTaskSpec(train_step=4), FrontEndParams())
        dm.setup()
        arrays[k] = (dm.arrays("train"), dm.sets["train"], dm)
    (_, _, rec_m, t_m), set_m, _ = arrays["mark"]
    (_, _, rec_e, t_e), set_e, dm_e = arrays["exclude"]
    for r, rid in enumerate(ids[:2]):
        attempt = stores["exclude"].read(rid, "attempt")
        n = int(stores["exclude"].manifest.set_index("recording_id").loc[rid, "perforation_index"])
        keep = attempt[:n] > 0
        assert not keep.all()
        assert set(t_e[rec_e == r]) == {i for i in t_m[rec_m == r] if keep[i]}
        assert dm_e.recordings[rid].keep is not None and (dm_e.recordings[rid].keep == keep).all()
    assert len(set_e) == len(t_e) < len(set_m) == len(t_m)


def test_attempt_channel_is_optional_in_the_schema(tmp_path):
    """A store without the attempt channel (the simulator's) is valid and reads as before."""
    assert not PERFORATION_SCHEMA.channel("attempt").required
    n = 50
    with StoreWriter(tmp_path / "s.h5", PERFORATION_SCHEMA) as w:
        w.add("D000", {"time": np.arange(n) / FS, "force": np.ones(n, np.float32), "depth": np.zeros(n)},
              {"demonstration": 0, "operator": "O1", "f_p": 1.0, "perforation_index": 40, "perforation_source": "simulator",
               "sample_rate_hz": FS, "source": "simulator"}, rates={"force": FS})
    store = open_store(tmp_path / "s.h5")
    assert not store.has_channel("D000", "attempt")


def test_unknown_settings_are_refused():
    with pytest.raises(KeyError, match=r"unknown importer.settings.attempts setting\(s\) \['min_cycles'\]; valid: segment"):
        cfg(attempts={"min_cycles": 3})
    with pytest.raises(KeyError, match=r"unknown importer.settings.saturation setting\(s\) \['range'\]"):
        cfg(saturation={"range": 3})
    with pytest.raises(KeyError, match=r"unknown importer.settings.detection setting\(s\) \['tolerance'\]"):
        cfg(detection={"tolerance": 3})


def test_readme_grasper_command_imports_the_lab_set(lab, tmp_path):
    """The grasper command of docs/importing.md (its overrides, with this test's files and store) and the other
    options it names (min_excursion_abs, retract_tolerance, choose, segment) through Hydra."""
    from datasets.perforation.importer import import_from_config
    from tests.conftest import compose_cfg

    truth, d = lab
    readme = ["importer.settings.delimiter=whitespace", "importer.settings.time_format=ms",
              "importer.settings.columns={time: t_ms, force: F_N, depth: jaw_deg}", "importer.settings.depth_unit=deg",
              "importer.settings.detection.advance_sign=-1", "importer.settings.saturation.level_N=10",
              "importer.settings.saturation.action=exclude"]
    common = ["dataset=perforation", "importer=perforation", f"importer.files=[{d}/*.txt]",
              'importer.settings.filename_pattern="(?P<operator>[^_]+)_(?P<demonstration>\\d+)_(?P<condition>[a-z]+)"', *readme]
    for extra in ([], ["importer.settings.attempts.min_excursion_abs=2.0", "importer.settings.detection.retract_tolerance=0.5",
                       "importer.settings.detection.choose=last"]):
        out = import_from_config(compose_cfg("import", [*common, f"importer.out={tmp_path}/g{len(extra)}.h5", *extra]))
        man = manifest(out)
        for rid, (n, true) in truth.items():
            assert man.loc[rid, "n_attempts"] == n and bool(man.loc[rid, "perforated"]) == (true is not None), rid
            if true is not None:
                assert man.loc[rid, "perforation_attempt"] == n and abs(man.loc[rid, "perforation_index"] - true) <= 3, rid
        assert (man["saturated_samples"] == 0).all() and (man["saturation_action"] == "exclude").all()
    one = import_from_config(compose_cfg("import", [*common, f"importer.out={tmp_path}/one.h5", "importer.settings.attempts.segment=false"]))
    assert (manifest(one)["n_attempts"] == 1).all()
