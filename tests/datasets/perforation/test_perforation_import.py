"""Perforation import of recordings as labs hand them over (issue 11): traces of repeated grasp /
release cycles, traces without tissue or without a cut-through, a tear among releases, several
tears; event-free recordings said by a marker column, a file-name field or detection; the shared
text import and file selection; event-free recordings in the fold data, the false-alarm metrics
and Table I's footnote. Every file is made in the test."""

from __future__ import annotations

import logging

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from core.errors import DataValidationError
from datasets.perforation.datamodule import PerforationDataModule, RiskTaskSpec
from datasets.perforation.frontend import FrontEndParams
from datasets.perforation.generate import simulate_demonstration
from datasets.perforation.importer import (
    DropDetection,
    PerforationImportConfig,
    detect_events,
    detect_perforation,
    import_demonstrations,
    import_from_config,
)
from datasets.perforation.labels import EVENT_FREE
from datasets.store.reader import open_store
from pipelines.families.perforation.false_alarms import alarm_onsets, false_alarm_metrics, false_alarm_note, pooled_false_alarms
from pipelines.fold_loop import write_evaluation_tables

FS = 1000.0


def squeezes(n_cycles: int, tissue: bool = True, tears: dict[int, float] | None = None, seed: int = 0):
    """A grasp / release trace at 1 kHz: per cycle the jaws close from 0 to 3 mm in 0.4 s (tissue
    contact from 1 mm, force 1.5 N/mm^1.5 x (x - 1)^1.5, up to about 4.2 N), hold 0.1 s, open to 0
    in 15 ms (the release: the force falls with the jaws) and rest 0.2 s. ``tears``: cycle -> jaw
    closure (mm) where the tissue tears: the force falls to 0.15 N within 3 ms while the jaws keep
    closing. Returns time (s), force (N), closure (mm) and the true tears [(first sample after the
    peak, peak force N)]."""
    rng = np.random.default_rng(seed)
    close, hold, open_, rest = (np.linspace(0, 3, 400, endpoint=False), np.full(100, 3.0), np.linspace(3, 0, 15, endpoint=False),
                                np.zeros(200))
    x_parts, f_parts, true = [], [], []
    start = 0
    for c in range(n_cycles):
        x = np.concatenate([close, hold, open_, rest])
        f = 1.5 * np.clip(x - 1.0, 0.0, None) ** 1.5 if tissue else np.zeros_like(x)
        x_tear = (tears or {}).get(c)
        if x_tear is not None:
            i = int(np.searchsorted(close, x_tear))
            true.append((start + i + 1, float(f[i])))
            fall = np.linspace(f[i], 0.15, 4)[1:]
            f[i + 1 : i + 4] = fall
            f[i + 4 :] = np.minimum(f[i + 4 :], 0.15)
        x_parts.append(x)
        f_parts.append(f)
        start += len(x)
    x, f = np.concatenate(x_parts), np.concatenate(f_parts)
    f = f + rng.normal(0, 0.03, len(f))
    return np.arange(len(f)) / FS, f, x, true


def write_trace(path, t, f, x, marker=None, delimiter=",", newline="\n", trailing="", blank_first=False, comment=None):
    cols = ["time", "force", "depth"] + (["perforation"] if marker is not None else [])
    lines = ([""] if blank_first else []) + ([comment] if comment else []) + [delimiter.join(cols) + trailing]
    data = np.column_stack([t, f, x] + ([marker] if marker is not None else []))
    lines += [delimiter.join(f"{v:.6f}" for v in r) + trailing for r in data]
    path.write_bytes((newline.join(lines) + newline).encode())
    return path


def cfg(**kw) -> PerforationImportConfig:
    base = {"columns": {"time": "time", "force": "force", "depth": "depth"}}
    base.update(kw)
    return PerforationImportConfig.from_config(base)


def manifest(store_path) -> pd.DataFrame:
    return open_store(store_path).manifest.set_index("recording_id")


def test_release_cycles_are_releases_not_tears(tmp_path):
    t, f, x, _ = squeezes(15)
    # the gap: without the displacement every release is a 50 % drop within 20 ms, the largest one "the perforation"
    assert detect_perforation(f, FS, DropDetection()) is not None
    events = detect_events(f, x, FS, DropDetection())
    assert len(events) == 15 and all(e.release for e in events)
    assert detect_perforation(f, FS, DropDetection(), depth=x) is None
    row = manifest(import_demonstrations([write_trace(tmp_path / "O1_1.csv", t, f, x)], tmp_path / "s.h5", cfg())).loc["O1-D001"]
    assert row["perforation_source"] == "none_detected" and not row["perforated"] and pd.isna(row["f_p"])
    assert row["perforation_index"] == len(t) and row["releases_rejected"] == 15 and row["candidate_events"] == 0
    assert "15 drop(s) rejected as releases" in row["perforation_reason"]


def test_trace_without_tissue_has_no_candidate(tmp_path):
    t, f, x, _ = squeezes(12, tissue=False)
    assert detect_events(f, x, FS, DropDetection()) == []
    row = manifest(import_demonstrations([write_trace(tmp_path / "O1_2.csv", t, f, x)], tmp_path / "s.h5", cfg())).iloc[0]
    assert row["perforation_source"] == "none_detected" and row["releases_rejected"] == 0 and not row["perforated"]


def test_one_tear_among_releases_is_found(tmp_path, caplog):
    """A tear in cycle 8 of 12: ``choose: largest`` takes it (any attempt); the default ``last``
    takes only a tear of the final attempt, so this mid-recording drop is reported, not taken (issue 22)."""
    t, f, x, true = squeezes(12, tears={7: 2.6})
    (index, f_p), = true
    path = write_trace(tmp_path / "O1_3.csv", t, f, x)
    with caplog.at_level(logging.WARNING):
        row = manifest(import_demonstrations([path], tmp_path / "s.h5", cfg(detection={"choose": "largest"}))).iloc[0]
    assert row["perforation_source"] == "detected" and row["perforated"] and row["perforation_attempt"] == 8
    assert abs(int(row["perforation_index"]) - index) <= 3 and row["f_p"] == pytest.approx(f_p, abs=0.1)
    # the tear cycle's own release starts from 0.15 N: no candidate; the other 11 releases are rejected
    assert row["candidate_events"] == 1 and row["releases_rejected"] == 11 and row["detection_warning"] == ""
    assert not caplog.records
    with caplog.at_level(logging.WARNING):
        last = manifest(import_demonstrations([path], tmp_path / "l.h5", cfg())).iloc[0]
    assert last["perforation_source"] == "none_detected" and not last["perforated"] and last["events_elsewhere"] == 1
    assert "outside the final attempt (12 of 12) not taken" in last["detection_warning"] and "attempt 8" in caplog.text


def test_several_tears_warn_and_choose_first_or_largest(tmp_path, caplog):
    t, f, x, true = squeezes(10, tears={2: 2.2, 6: 2.8})  # a small tear (about 1.7 N) then a larger one (about 3.3 N)
    path = write_trace(tmp_path / "O1_4.csv", t, f, x)
    det = {"min_peak_fraction": 0.3, "choose": "largest"}
    with caplog.at_level(logging.WARNING, logger="datasets.perforation.importer"):
        largest = manifest(import_demonstrations([path], tmp_path / "a.h5", cfg(detection=det))).iloc[0]
    assert largest["candidate_events"] == 2 and abs(int(largest["perforation_index"]) - true[1][0]) <= 3
    assert "2 candidate events" in largest["detection_warning"] and "chose the largest" in largest["detection_warning"]
    assert any("2 candidate events" in r.getMessage() and str(path) in r.getMessage() for r in caplog.records)
    first = manifest(import_demonstrations([path], tmp_path / "b.h5", cfg(detection={**det, "choose": "first"}))).iloc[0]
    assert abs(int(first["perforation_index"]) - true[0][0]) <= 3 and first["f_p"] == pytest.approx(true[0][1], abs=0.1)
    # the minimum peak relative to the attempt's largest force; one attempt (segment: false) is the whole trace,
    # whose 50 % the small tear does not reach: no candidate
    default = manifest(import_demonstrations([path], tmp_path / "c.h5", cfg(attempts={"segment": False},
                                                                             detection={"choose": "largest"}))).iloc[0]
    assert default["candidate_events"] == 1 and default["detection_warning"] == "" and default["n_attempts"] == 1
    # segmented, each tear is a candidate of its own attempt; the default choose=last takes neither (cycle 10 is the final one)
    last = manifest(import_demonstrations([path], tmp_path / "f.h5", cfg())).iloc[0]
    assert last["n_attempts"] == 10 and last["perforation_source"] == "none_detected" and last["events_elsewhere"] == 2
    off = manifest(import_demonstrations([path], tmp_path / "d.h5", cfg(detection={"choose": "none"}))).iloc[0]
    assert off["perforation_source"] == "none_declared" and "choose=none" in off["perforation_reason"]


def test_advance_sign_for_a_closing_angle():
    t, f, x, true = squeezes(6, tears={3: 2.5})
    angle = 40.0 - 10.0 * x  # a jaw angle (deg) that shrinks as the jaws close
    # read with the wrong sign, the jaws opening looks like advancing: releases pass, the tear is rejected
    wrong = detect_events(f, angle, FS, DropDetection())
    assert [e.release for e in wrong if abs(e.index - true[0][0]) <= 3] == [True] and sum(not e.release for e in wrong) == 5
    index, _ = detect_perforation(f, FS, DropDetection(advance_sign=-1), depth=angle)
    assert abs(index - true[0][0]) <= 3


def test_marker_and_declared_event_free(tmp_path):
    t, f, x, true = squeezes(5, tears={4: 2.5})
    zero = np.zeros(len(t))
    write_trace(tmp_path / "O1_1.csv", t, f, x, marker=zero)
    marked = (np.arange(len(t)) >= true[0][0]).astype(float)
    write_trace(tmp_path / "O1_2.csv", t, f, x, marker=marked)
    c = cfg(columns={"time": "time", "force": "force", "depth": "depth", "perforation": "perforation"})
    man = manifest(import_demonstrations(str(tmp_path / "O1_*.csv"), tmp_path / "m.h5", c))
    assert man.loc["O1-D001", "perforation_source"] == "none_marker" and "stays zero" in man.loc["O1-D001", "perforation_reason"]
    assert man.loc["O1-D002", "perforation_source"] == "column" and man.loc["O1-D002", "perforation_index"] == true[0][0]

    # a file-name field declares it: the tear in 'intact' files is not looked for
    pattern = r"(?P<operator>[^_]+)_(?P<demonstration>\d+)_(?P<perforated>[a-z]+)"
    tt, ff, xx, _ = squeezes(5)
    write_trace(tmp_path / "S2_3_intact.txt", tt, ff, xx)
    write_trace(tmp_path / "S2_4_cut.txt", t, f, x)
    man = manifest(import_demonstrations(str(tmp_path / "S2_*.txt"), tmp_path / "d.h5", cfg(filename_pattern=pattern)))
    assert man.loc["S2-D003-intact", "perforation_source"] == "none_declared" and not man.loc["S2-D003-intact", "perforated"]
    assert man.loc["S2-D004-cut", "perforation_source"] == "detected"
    # defaults declare a whole folder
    man = manifest(import_demonstrations([tmp_path / "O1_1.csv"], tmp_path / "e.h5", cfg(defaults={"operator": "O1", "perforated": False})))
    assert man.iloc[0]["perforation_source"] == "none_declared"
    # contradictions are refused, naming the file
    write_trace(tmp_path / "S3_5_cut.txt", tt, ff, xx)  # declared cut, but only releases
    with pytest.raises(DataValidationError, match="no perforation found \\(declared with an event\\)") as err:
        import_demonstrations([tmp_path / "S3_5_cut.txt"], tmp_path / "x.h5", cfg(filename_pattern=pattern))
    assert "S3_5_cut.txt" in str(err.value) and not (tmp_path / "x.h5").exists()
    write_trace(tmp_path / "S3_6_intact.csv", t, f, x, marker=marked)
    with pytest.raises(DataValidationError, match="declared event-free .* but the perforation column marks"):
        import_demonstrations([tmp_path / "S3_6_intact.csv"], tmp_path / "y.h5",
                              cfg(filename_pattern=pattern, columns={"time": "time", "force": "force", "depth": "depth", "perforation": "perforation"}))
    with pytest.raises(DataValidationError, match="detection.require_event is true"):
        import_demonstrations([tmp_path / "S2_3_intact.txt"], tmp_path / "z.h5", cfg(detection={"require_event": True}))
    with pytest.raises(ValueError, match="choose must be one of last, first, largest, none"):
        cfg(detection={"choose": "biggest"})


def test_instrument_text_files_and_selection(tmp_path):
    t, f, x, true = squeezes(4, tears={3: 2.5})
    raw = tmp_path / "raw"
    (raw / "day1").mkdir(parents=True)
    # a blank first line, CRLF, a trailing backslash, a comment line, whitespace between the fields
    write_trace(raw / "day1/op1_01_liver_fast.log", t, f, x, delimiter="\t ", newline="\r\n", trailing=" \\", blank_first=True,
                comment="# logger v3, N and mm")
    write_trace(raw / "day1/op1_01_kidney_slow.log", t, f, x, delimiter=" ", newline="\r\n", trailing="\\")
    write_trace(raw / "day1/op1_02_liver_calib.log", t, f, x, delimiter=" ", trailing="\\")
    pattern = r"(?P<operator>[^_]+)_(?P<demonstration>\d+)_(?P<tissue>[a-z]+)_(?P<speed>[a-z]+)"
    text = {"delimiter": "whitespace", "strip_trailing": "\\", "filename_pattern": pattern}
    # without strip_trailing the backslash spoils the last column, as the issue reported
    with pytest.raises(DataValidationError, match="column 'depth' for 'depth' not found"):
        import_demonstrations(f"{raw}/**/*.log", tmp_path / "bad.h5", cfg(delimiter="whitespace", filename_pattern=pattern))
    out = import_demonstrations([f"{raw}/**/*.log", f"{raw}/*.none"], tmp_path / "s.h5", cfg(**text), exclude=["*_calib.log"])
    man = manifest(out)
    assert sorted(man.index) == ["op1-D001-kidney-slow", "op1-D001-liver-fast"]  # the file-name fields keep the ids apart
    assert man.loc["op1-D001-liver-fast", "tissue"] == "liver" and man.loc["op1-D001-kidney-slow", "speed"] == "slow"
    assert (man["perforation_source"] == "detected").all() and (abs(man["perforation_index"] - true[0][0]) <= 3).all()
    np.testing.assert_allclose(open_store(out).read("op1-D001-liver-fast", "depth"), x, atol=1e-6)
    # an id made from two files names both
    with pytest.raises(DataValidationError, match="recording id 'op1-D001' is also made from") as err:
        import_demonstrations(f"{raw}/**/*.log", tmp_path / "dup.h5", cfg(**text, id_format="{operator}-D{demonstration:03d}"))
    assert "kidney_slow" in str(err.value) and "liver_fast" in str(err.value) and not (tmp_path / "dup.h5").exists()
    # a short row is a short row
    bad = raw / "op1_03_liver_fast.log"
    bad.write_text("time force depth\\\n0.0 0.1 0.0\\\n0.001 0.1\\\n")
    with pytest.raises(DataValidationError, match="line 3 has 2 fields, expected 3"):
        import_demonstrations([bad], tmp_path / "short.h5", cfg(**text))
    with pytest.raises(DataValidationError, match="all excluded"):
        import_demonstrations(f"{raw}/**/*.log", tmp_path / "none.h5", cfg(**text), exclude="*.log")


def test_import_from_config_with_a_list_of_globs(tmp_path):
    from tests.conftest import compose_cfg

    t, f, x, _ = squeezes(3, tears={1: 2.5})
    write_trace(tmp_path / "O1_1.csv", t, f, x)
    write_trace(tmp_path / "O1_2.txt", t, f, x, delimiter=";")
    write_trace(tmp_path / "O1_3_skip.csv", t, f, x)
    c = compose_cfg("import", ["dataset=perforation", "importer=perforation", f"importer.files=[{tmp_path}/*.csv,{tmp_path}/*.txt]",
                               "importer.exclude=[*_skip.csv]", f"importer.out={tmp_path}/s.h5", "importer.settings.delimiter=whitespace"])
    with pytest.raises(DataValidationError, match=r"column 'time' for 'time' not found; columns: \['time,force,depth'\]"):
        import_from_config(c)  # O1_1.csv has commas, not blanks: its header is one column
    c.importer.settings.delimiter = ","
    c.importer.files = [f"{tmp_path}/*.csv"]
    assert list(manifest(import_from_config(c)).index) == ["O1-D001"]


# -- event-free recordings in the fold data and the evaluation ---------------------------------------


@pytest.fixture(scope="module")
def mixed_store(tmp_path_factory):
    """4 simulated demonstrations (perforating) + 4 event-free traces (squeezes with and without
    tissue), imported through the importer: the perforation_source of each recording."""
    d = tmp_path_factory.mktemp("mixed")
    for i in range(4):
        a, _ = simulate_demonstration(100 + i, 2)
        write_trace(d / f"D1_{i + 1}.csv", a["time"], a["force"], a["depth"])
    for i in range(4):
        t, f, x, _ = squeezes(12, tissue=i % 2 == 0, seed=i)
        write_trace(d / f"F1_{i + 1}.csv", t, 2.0 * f, x)  # forces up to about 8 N: above the films' level-2 thresholds
    return import_demonstrations(str(d / "*.csv"), d / "mixed.h5", cfg())


def test_mixed_store_sources(mixed_store):
    man = manifest(mixed_store)
    assert (man.loc[[f"D1-D00{i}" for i in range(1, 5)], "perforation_source"] == "detected").all()
    assert (man.loc[[f"F1-D00{i}" for i in range(1, 5)], "perforation_source"] == "none_detected").all()
    assert man.loc["F1-D001", "releases_rejected"] == 12 and man.loc["F1-D002", "releases_rejected"] == 0


def test_datamodule_keeps_event_free_out_of_training_and_levels(mixed_store):
    store = open_store(mixed_store)
    train, test = ["D1-D001", "D1-D002", "D1-D003", "F1-D001", "F1-D002"], ["D1-D004", "F1-D003", "F1-D004"]
    dm = PerforationDataModule(store, train, [], test, RiskTaskSpec(train_step=4, history=3), FrontEndParams())
    dm.setup()
    man = store.manifest.set_index("recording_id")
    free = dm.recordings["F1-D003"]
    assert not free.perforated and np.isnan(free.f_p) and len(free.levels) == man.loc["F1-D003", "n_samples"] and (free.levels == EVENT_FREE).all()
    X, y, rec, _ = dm.arrays("train")
    assert (y >= 0).all() and set(rec) == {0, 1, 2}  # only the perforating demonstrations carry levels
    assert len(y) == sum((int(man.loc[r, "perforation_index"]) + 3) // 4 for r in train[:3])
    assert len(dm.sets["train"].rec_ids) == 3 and dm.sets["test"].rec_ids == test
    _, yt, rect, _ = dm.arrays("test", include_event_free=True)
    assert (yt[rect == 1] == EVENT_FREE).all() and (yt[rect == 0] >= 0).all() and len(yt) == man.loc[test, "n_samples"].sum() - (
        man.loc["D1-D004", "n_samples"] - man.loc["D1-D004", "perforation_index"])
    assert dm.perforated_ids("test") == ["D1-D004"] and dm.event_free_ids("train") == ["F1-D001", "F1-D002"]


def test_fold_whose_validation_recordings_are_all_event_free(mixed_store, caplog):
    store = open_store(mixed_store)
    dm = PerforationDataModule(store, ["D1-D001", "D1-D002"], ["F1-D001"], ["D1-D004"], RiskTaskSpec(), FrontEndParams())
    dm.setup()
    assert "val" not in dm.sets and dm.arrays("val")[1].size == 0  # no level to validate on
    with caplog.at_level(logging.WARNING):
        loader = dm.val_dataloader()
    assert loader.dataset is dm.sets["train"] and "event-free" in caplog.text


def test_hdf5_event_free_by_marker_and_by_detection(tmp_path):
    import h5py

    t, f, x, _ = squeezes(6)
    for name, marker in (("O1_1.h5", True), ("O1_2.h5", False)):
        with h5py.File(tmp_path / name, "w") as h5:
            h5["t"], h5["fz"], h5["z"] = t, f, x
            if marker:
                h5["cut"] = np.zeros(len(t))
    cols = {"time": "t", "force": "fz", "depth": "z"}
    man = manifest(import_demonstrations([tmp_path / "O1_1.h5"], tmp_path / "a.h5", cfg(format="hdf5", columns={**cols, "perforation": "cut"})))
    assert man.iloc[0]["perforation_source"] == "none_marker"
    man = manifest(import_demonstrations([tmp_path / "O1_2.h5"], tmp_path / "b.h5", cfg(format="hdf5", columns=cols)))
    assert man.iloc[0]["perforation_source"] == "none_detected" and man.iloc[0]["releases_rejected"] == 6


def test_hdf5_time_unit_is_never_assumed(tmp_path):
    """An HDF5 time in ms read as s would make a 4.5 s trace 4500 s long: a strftime time_format, an
    unknown unit attribute or one contradicting the setting is refused, naming file and field; a
    unit attribute that agrees (or none) is used as configured."""
    import h5py

    t, f, x, _ = squeezes(6)
    cols = {"time": "t", "force": "fz", "depth": "z"}

    def write(name: str, unit: str | None, scale: float = 1.0):
        with h5py.File(tmp_path / name, "w") as h5:
            h5["t"], h5["fz"], h5["z"] = t * scale, f, x
            if unit is not None:
                h5["t"].attrs["units"] = unit
        return tmp_path / name

    with pytest.raises(DataValidationError, match=r"time_format '%H:%M:%S' is not a unit") as err:
        import_demonstrations([write("O1_1.h5", None)], tmp_path / "a.h5", cfg(format="hdf5", columns=cols, time_format="%H:%M:%S"))
    assert err.value.field == "time_format" and "O1_1.h5" in str(err.value)
    with pytest.raises(DataValidationError, match=r"unit is 'ticks'") as err:
        import_demonstrations([write("O1_2.h5", "ticks")], tmp_path / "b.h5", cfg(format="hdf5", columns=cols))
    assert err.value.field == "t" and "O1_2.h5" in str(err.value)
    with pytest.raises(DataValidationError, match=r"unit is 'ms'.*time_format=s: set time_format=ms"):
        import_demonstrations([write("O1_3.h5", "ms", 1000.0)], tmp_path / "c.h5", cfg(format="hdf5", columns=cols))
    ms = open_store(import_demonstrations([tmp_path / "O1_3.h5"], tmp_path / "d.h5", cfg(format="hdf5", columns=cols, time_format="ms")))
    assert ms.read(ms.recording_ids[0], "time")[-1] == pytest.approx(t[-1] - t[0])
    plain = open_store(import_demonstrations([write("O1_4.h5", "seconds")], tmp_path / "e.h5", cfg(format="hdf5", columns=cols)))
    assert plain.read(plain.recording_ids[0], "time")[-1] == pytest.approx(t[-1] - t[0])


def test_false_alarm_metrics_by_hand():
    table = pd.DataFrame({"recording_id": ["a"] * 5 + ["b"] * 3, "t": [4, 0, 1, 2, 3, 0, 1, 2], "pred": [2, 0, 2, 2, 0, 0, 0, 1]})
    m = false_alarm_metrics(table, "pred", {"a": 30.0, "b": 90.0}, prefix="online.")
    # a: 0 2 2 0 2 in time order -> 2 onsets, 3 alarm samples; b: no level 2
    assert m["online.false_alarm.n_onsets"] == 2 and m["online.false_alarm.n_alarmed"] == 1 and m["online.false_alarm.n_recordings"] == 2
    assert m["online.false_alarm.minutes"] == pytest.approx(2.0) and m["online.false_alarm.per_min"] == pytest.approx(1.0)
    assert m["online.false_alarm.share_recordings"] == 0.5 and m["online.false_alarm.share_samples"] == pytest.approx(3 / 8)
    assert false_alarm_metrics(table.iloc[:0], "pred", {}) == {}
    # a flicker: runs at t = 1-2 and t = 4 are 2 samples apart, merged with a gap of 2 samples, not of 1
    assert false_alarm_metrics(table, "pred", {"a": 30.0, "b": 90.0}, merge_gap_samples=2)["false_alarm.n_onsets"] == 1
    assert false_alarm_metrics(table, "pred", {"a": 30.0, "b": 90.0}, merge_gap_samples=1)["false_alarm.n_onsets"] == 2
    assert alarm_onsets(np.arange(6), np.array([1, 1, 0, 1, 0, 1], bool)) == 3 and alarm_onsets(np.arange(3), np.zeros(3, bool)) == 0
    folds = [{"false_alarm.n_recordings": 2, "false_alarm.n_alarmed": 1, "false_alarm.n_onsets": 3, "false_alarm.minutes": 1.0},
             {"acc_level0": 1.0}, {"false_alarm.n_recordings": 2, "false_alarm.n_alarmed": 2, "false_alarm.n_onsets": 1, "false_alarm.minutes": 3.0}]
    p = pooled_false_alarms(folds)
    assert p["share_recordings"] == 0.75 and p["per_min"] == 1.0
    assert "3 of 4 event-free test recordings (75 %), 1.00 alarm onsets per minute over 4.0 min" in false_alarm_note(folds)
    assert "not measured" in false_alarm_note(folds, prefix="online.")


def test_rule_raises_false_alarms_on_event_free_traces(mixed_store, tmp_path):
    """The force-ratio rule through the family's evaluation: per-level metrics on the perforating
    test demonstration only (sklearn recall as the reference), false alarms on the event-free ones."""
    from sklearn.metrics import recall_score

    from models.perforation.force_ratio import ForceRatioRule
    from pipelines.families.perforation.adapter import ForceRatioFoldEstimator, PerforationFamily

    store = open_store(mixed_store)
    train, test = ["D1-D001", "D1-D002", "D1-D003", "F1-D001"], ["D1-D004", "F1-D003", "F1-D004"]
    dm = PerforationDataModule(store, train, [], test, RiskTaskSpec(), FrontEndParams())
    dm.setup()
    est = ForceRatioFoldEstimator(ForceRatioRule())
    est.fit_fold(dm)
    assert est.rule.f_p_ref == pytest.approx(np.mean([dm.recordings[r].f_p for r in train[:3]]))
    preds = est.predict_fold(dm)
    evaluation = PerforationFamily().evaluate(OmegaConf.create({"name": "t", "evaluation": {"n_plots": 1}}), dm, preds, tmp_path)
    metrics, artifacts = evaluation.metrics, write_evaluation_tables(evaluation, tmp_path) + evaluation.plots
    X, y, _, _ = dm.arrays("test")
    ref = recall_score(y, est.rule.predict_force(X[:, 0]), labels=[0, 1, 2], average=None, zero_division=0)
    assert metrics["acc_level0"] == pytest.approx(ref[0]) and metrics["acc_level2"] == pytest.approx(ref[2])
    assert metrics["n_samples"] == len(y)
    # reference: level 2 = f_hat >= alpha_2 f_p_ref on the features the rule reads, onsets counted with numpy
    _, hi = est.rule.thresholds_N
    for prefix, feats in (("", "features"), ("online.", "online")):
        alarm = {r: getattr(dm.recordings[r], feats)[:, 0] >= hi for r in ("F1-D003", "F1-D004")}
        onsets = sum(int(a[0]) + int(np.sum(a[1:] & ~a[:-1])) for a in alarm.values())
        minutes = sum(len(a) for a in alarm.values()) / FS / 60
        assert metrics[f"{prefix}false_alarm.n_recordings"] == 2
        assert metrics[f"{prefix}false_alarm.n_alarmed"] == sum(a.any() for a in alarm.values())
        assert metrics[f"{prefix}false_alarm.n_onsets"] == onsets and metrics[f"{prefix}false_alarm.per_min"] == pytest.approx(onsets / minutes)
        assert alarm["F1-D003"].any()  # squeezing tissue up to about 8 N, far above 0.4 x f_p_ref: an alarm on a trace that never tears
    table = pd.read_csv(tmp_path / "predictions.csv")
    assert set(table["recording_id"]) == set(test) and (table.loc[table["recording_id"] != "D1-D004", "y"] == EVENT_FREE).all()
    assert any(p.name == "timeline_D1-D004.png" for p in artifacts)


def test_table1_footnote_reports_false_alarms(tmp_path):
    from pipelines.families.perforation.tables import write_table1

    fold = {"n_level0": 10, "correct_level0": 9, "acc_level0": 0.9, "n_level1": 2, "correct_level1": 1, "acc_level1": 0.5,
            "n_level2": 4, "correct_level2": 4, "acc_level2": 1.0, "false_alarm.n_recordings": 2, "false_alarm.n_alarmed": 1,
            "false_alarm.n_onsets": 5, "false_alarm.minutes": 2.5}
    write_table1([("fold0", fold), ("fold1", {k: v for k, v in fold.items() if not k.startswith("false_alarm")})], tmp_path, "x")
    md = (tmp_path / "table1_cross_validation.md").read_text()
    assert "1 of 2 event-free test recordings (50 %), 2.00 alarm onsets per minute over 2.5 min" in md
    assert "False alarms (event-free)" in md and "1/2 (pooled)" in md
    write_table1([("fold0", {k: v for k, v in fold.items() if not k.startswith("false_alarm")})], tmp_path / "b", "x")
    assert "False alarms not measured" in (tmp_path / "b/table1_cross_validation.md").read_text()


@pytest.mark.slow
def test_fold_loop_reports_false_alarms_on_an_imported_store(mixed_store, tmp_path):
    """The force-ratio rule through the fold loop on the imported store with event-free traces: the
    false alarms in the fold metrics, their aggregate and Table I's footnote."""
    import pipelines.fold_loop as fold_loop
    from tests.conftest import compose_cfg, tmp_overrides

    c = compose_cfg("train", ["experiment=perforation_force_ratio", f"dataset.store={mixed_store}", "dataset.simulate_if_missing=false",
                              "evaluation.n_plots=0", *tmp_overrides(tmp_path)])
    agg = fold_loop.run_experiment(c)
    assert agg["false_alarm.n_recordings.mean"] > 0 and "online.false_alarm.per_min.mean" in agg and "acc_level0.mean" in agg
    table1 = next(tmp_path.rglob("table1_cross_validation.md")).read_text()
    assert "event-free test recordings" in table1 and "alarm onsets per minute" in table1


@pytest.mark.slow
def test_tables_for_a_custom_perforation_experiment_by_name(tmp_path):
    """``evaluate.py dataset=perforation mode=tables name=<experiment>``: Table I and the comparison
    of any completed experiment by its name, in its report folder; an unknown name lists the known."""
    from pipelines.families.perforation.tables import perforation_tables_from_runs
    from pipelines.fold_loop import run_experiment
    from tests.conftest import compose_cfg, tmp_overrides

    common = ["size=smoke", *tmp_overrides(tmp_path)]
    run_experiment(compose_cfg("train", ["experiment=perforation_force_ratio", "name=my_cutting_lab", *common]))
    df = perforation_tables_from_runs(compose_cfg("evaluate", ["dataset=perforation", "mode=tables", "name=my_cutting_lab", *common]))
    assert list(df["experiment"]) == ["my_cutting_lab"]
    out = tmp_path / "reports/my_cutting_lab"
    assert "Risk level 2" in (out / "table1_cross_validation.md").read_text() and "my_cutting_lab" in (out / "model_comparison.md").read_text()
    with pytest.raises(ValueError, match="no completed experiment 'nope'.*my_cutting_lab"):
        perforation_tables_from_runs(compose_cfg("evaluate", ["dataset=perforation", "mode=tables", "name=nope", *common]))


def test_headerless_column_names_and_a_truncated_last_line(tmp_path, caplog):
    """A headerless trace maps its columns by the names ``column_names`` gives; a last line cut off
    mid-row (no line end) is refused with its line number (CR LF counted as one line), or dropped with
    a warning under ``allow_truncated_last_line``."""
    t, f, x, _ = squeezes(3)
    rows = [f"{a:.6f},{b:.6f},{c:.6f}" for a, b, c in zip(t, f, x, strict=True)]
    path = tmp_path / "O1_7.csv"
    path.write_bytes(("\r\n".join(rows) + "\r\n").encode())
    named = cfg(header=False, column_names=["t", "fz", "jaw"], columns={"time": "t", "force": "fz", "depth": "jaw"})
    store = open_store(import_demonstrations([path], tmp_path / "n.h5", named))
    np.testing.assert_allclose(store.read("O1-D007", "force"), f, atol=1e-6)
    cut = tmp_path / "O1_8.csv"
    cut.write_bytes(("\r\n".join(rows) + "\r\n" + "9.9,0.1").encode())
    with pytest.raises(DataValidationError, match=f"line {len(rows) + 1}") as err:
        import_demonstrations([cut], tmp_path / "c.h5", named)
    assert "allow_truncated_last_line" in str(err.value) and not (tmp_path / "c.h5").exists()
    allowed = cfg(header=False, column_names=["t", "fz", "jaw"], columns={"time": "t", "force": "fz", "depth": "jaw"},
                  allow_truncated_last_line=True)
    with caplog.at_level("WARNING"):
        kept = open_store(import_demonstrations([cut], tmp_path / "a.h5", allowed))
    assert len(kept.read("O1-D008", "force")) == len(rows) and "truncated" in caplog.text.lower()
