"""Issue 22, items 6-8 (and the scleral side of 4): a raw interrogator log (``HH-MM-SS.ffffff: w1,
w2 , ..., w9``, headerless, fibre-major) imports as written; the channel order is declared and
checked against the bands, dropped columns are named, a clock passing midnight is read as such;
force from wavelengths needs a declared calibration (refused without one, the source in the
manifest); a reference window longer than the recording is refused. Every file is written here."""

from __future__ import annotations

import logging
import shlex
from pathlib import Path

import numpy as np
import pytest
import yaml

from core.errors import user_errors_without_traceback
from datasets.scleral.fbg import FBGCalibration, forward_shifts
from datasets.scleral.importer import NO_CALIBRATION, TextImportConfig, import_from_config, import_text_recordings
from datasets.store import DataValidationError, open_store
from tests.conftest import compose_cfg

RATE = 200.0
BANDS = (1535.0, 1545.0, 1555.0)              # segment I, II, III gratings: the same set on each fibre
NAMES = [f"f{f}s{s}" for f in (1, 2, 3) for s in (1, 2, 3)]   # fibre-major, as the interrogator lists its channels' peaks
FIBRE_MAJOR_FBG = NAMES
SEGMENT_MAJOR_FBG = [f"f{f}s{s}" for s in (1, 2, 3) for f in (1, 2, 3)]


def applied_force(n: int) -> np.ndarray:
    """(n, 2) mN: zero for the first 60 samples (the unloaded reference), then a slow push."""
    t = np.arange(n) / RATE
    ramp = np.clip(t - 0.3, 0, None)
    return np.stack([80 * np.sin(2.0 * ramp), 60 * (1 - np.cos(1.5 * ramp))], axis=1) * (t > 0.3)[:, None]


def wavelengths_nm(n: int, cal: FBGCalibration | None = None) -> np.ndarray:
    """(n, 3 segments, 3 fibres) absolute wavelengths (nm) of the force above, through Eq. 6 plus a
    common temperature drift (segment III: the drift alone)."""
    force = applied_force(n)
    shifts = forward_shifts(force, np.array([15.0, 19.0]), cal or FBGCalibration())                  # (n, 2, 3) pm
    drift = np.linspace(0, 8.0, n)[:, None, None]                                # pm, common to every grating
    seg3 = np.zeros((n, 1, 3))
    lam = np.concatenate([shifts, seg3], axis=1) + drift
    base = np.array(BANDS)[None, :, None] + 0.02 * np.arange(3)[None, None, :]   # fibres a little apart
    return base + lam / 1000.0


def clock(n: int, start: str = "10-15-00.000000") -> list[str]:
    h, m, s = start.split("-")
    t0 = int(h) * 3600 + int(m) * 60 + float(s)
    out = []
    for i in range(n):
        x = (t0 + i / RATE) % 86400
        out.append(f"{int(x // 3600):02d}-{int(x % 3600 // 60):02d}-{x % 60:09.6f}")
    return out


def raw_log(path: Path, n: int = 400, start: str = "10-15-00.000000", extra: bool = False, cal: FBGCalibration | None = None) -> Path:
    """The interrogator's own text: ``HH-MM-SS.ffffff: w1, w2 , ...`` with padded commas, per fibre
    (channel) its segment I, II, III peaks; ``extra``: a tenth value (a spare channel)."""
    lam = wavelengths_nm(n, cal)                                # (n, segment, fibre)
    lines = []
    for stamp, row in zip(clock(n, start), lam, strict=True):
        values = [row[s, f] for f in range(3) for s in range(3)] + ([1560.5] if extra else [])
        lines.append(f"{stamp}: " + " , ".join(f"{v:.6f}" for v in values))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")
    return path


def raw_overrides(tmp_path: Path, *extra: str, files: str = "raw/*.log") -> list[str]:
    """The command line of the raw-interrogator example of docs/importing.md (no ``+``: every key is in the YAML)."""
    return [f"importer.files={tmp_path}/{files}", f"importer.out={tmp_path}/lab.h5",
            "importer.text.delimiter='\\s*[:,]\\s*'", "importer.text.header=false",
            f"importer.text.column_names=[time,{','.join(NAMES)}]", "importer.text.time_format='%H-%M-%S.%f'",
            "importer.text.channel_order=fibre_major", f"importer.text.columns.fbg=[{','.join(FIBRE_MAJOR_FBG)}]",
            "importer.text.reference_samples=40", *extra]


def test_a_raw_interrogator_log_imports_as_written(tmp_path):
    raw_log(tmp_path / "raw/S01_3.log", extra=True)
    spare = f"importer.text.column_names=[time,{','.join(NAMES)},spare]"
    store = open_store(import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper", spare))))
    assert store.recording_ids == ["S01-T003"]
    np.testing.assert_allclose(store.read("S01-T003", "force"), applied_force(400), atol=0.05)
    np.testing.assert_allclose(store.read("S01-T003", "time")[:3], [0.0, 0.005, 0.01], atol=1e-9)
    row = store.manifest.iloc[0]
    assert row["calibration"].startswith("paper") and row["channel_order"] == "fibre_major" and row["sample_rate_hz"] == RATE
    # segment III (not in Eq. 5-7) and the spare tenth value are named, not silently lost
    assert row["dropped_columns"] == "f1s3 (segment III) f2s3 (segment III) f3s3 (segment III) spare"
    assert row["midnight_wraps"] == 0


def test_a_line_pattern_reads_the_same_log(tmp_path):
    raw_log(tmp_path / "S01_3.log")
    groups = r"\s*,\s*".join(f"(?P<{n}>[-\d.]+)" for n in NAMES)
    cfg = TextImportConfig(columns={"time": "time", "fbg": FIBRE_MAJOR_FBG}, header=False, line_pattern=rf"(?P<time>[\d-]+\.\d+):\s*{groups}",
                           time_format="%H-%M-%S.%f", channel_order="fibre_major", reference_samples=40, calibration="paper")
    store = open_store(import_text_recordings(str(tmp_path / "*.log"), tmp_path / "p.h5", cfg))
    np.testing.assert_allclose(store.read("S01-T003", "force"), applied_force(400), atol=0.05)
    assert store.manifest.iloc[0]["dropped_columns"] == "f1s3 (segment III) f2s3 (segment III) f3s3 (segment III)"


def test_without_a_declared_calibration_the_import_is_refused(tmp_path, caplog):
    raw_log(tmp_path / "raw/S01_3.log")
    cfg = compose_cfg("import", raw_overrides(tmp_path))
    assert cfg.importer.text.calibration is None and cfg.dataset.calibration is not None  # the simulator's is not taken
    with pytest.raises(ValueError) as err:
        import_from_config(cfg)
    assert str(err.value) == NO_CALIBRATION and "importer.text.calibration=paper" in NO_CALIBRATION
    with caplog.at_level(logging.ERROR), pytest.raises(SystemExit) as stop:
        with user_errors_without_traceback(logging.getLogger("import"), "import"):
            import_from_config(cfg)
    assert stop.value.code == 1 and "needs a declared calibration" in caplog.text and "Traceback" not in caplog.text
    assert not (tmp_path / "lab.h5").exists()
    # force columns need none, and the manifest says so
    (tmp_path / "f").mkdir()
    (tmp_path / "f/S01_1.csv").write_text("t,fx,fy\n0,1,2\n0.01,2,3\n0.02,3,4\n")
    store = open_store(import_text_recordings(str(tmp_path / "f/*.csv"), tmp_path / "f.h5", TextImportConfig(columns={"time": "t", "force": ["fx", "fy"]})))
    assert store.manifest.iloc[0]["calibration"] == "not used (force columns)"


def test_a_calibration_file_is_applied_and_recorded(tmp_path):
    own = FBGCalibration(FBGCalibration().k_one * 2.0, FBGCalibration().k_two * 2.0, 4.0)  # a tool twice as sensitive
    raw_log(tmp_path / "raw/S01_3.log", cal=own)
    calib = tmp_path / "tool7.yaml"
    calib.write_text(yaml.safe_dump({"k_one": own.k_one.tolist(), "k_two": own.k_two.tolist(), "delta_l_mm": 4.0}))
    store = open_store(import_from_config(compose_cfg("import", raw_overrides(tmp_path, f"importer.text.calibration={calib}"))))
    np.testing.assert_allclose(store.read("S01-T003", "force"), applied_force(400), atol=0.05)
    assert store.manifest.iloc[0]["calibration"].startswith(f"file {calib} (sha256 ")
    # the paper's coefficients on this tool give twice the force: why a declaration is required
    paper = open_store(import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper",
                                                                              f"importer.out={tmp_path}/paper.h5"))))
    np.testing.assert_allclose(paper.read("S01-T003", "force"), 2 * applied_force(400), atol=0.1)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"k_one": [[1, 0], [0, 1]], "k_two": own.k_two.tolist(), "delta_l_mm": 4.0}))
    with pytest.raises(DataValidationError, match=r"file '.*bad.yaml': field 'k_one': k_one must be a 3 x 2 matrix"):
        import_from_config(compose_cfg("import", raw_overrides(tmp_path, f"importer.text.calibration={bad}")))
    with pytest.raises(DataValidationError, match=r"calibration file does not exist"):
        import_from_config(compose_cfg("import", raw_overrides(tmp_path, f"importer.text.calibration={tmp_path}/none.yaml")))
    with pytest.raises(DataValidationError, match=r"missing \['delta_l_mm'\], unknown \['dl'\]"):
        import_text_recordings(str(tmp_path / "raw/*.log"), tmp_path / "i.h5", TextImportConfig(
            columns={"time": 0, "fbg": list(range(1, 10))}, calibration={"k_one": own.k_one.tolist(), "k_two": own.k_two.tolist(), "dl": 4}))


def test_bad_layouts_are_located_one_line_errors(tmp_path):
    base = dict(columns={"time": 0, "fbg": list(range(1, 10))}, header=False, time_format="%H-%M-%S.%f", channel_order="fibre_major",
                reference_samples=40, calibration="paper")
    with pytest.raises(ValueError, match=r"delimiter '\[:,' is not a valid regular expression"):
        TextImportConfig(**base, delimiter="[:,")     # before: a TypeError traceback from the csv module
    with pytest.raises(ValueError, match=r"may not capture; write its groups as \(\?:\.\.\.\)"):
        TextImportConfig(**base, delimiter="(:|,)")
    with pytest.raises(ValueError, match=r"channel_order 'fibre'"):
        TextImportConfig(**{**base, "channel_order": "fibre"})
    f = raw_log(tmp_path / "S01_3.log")
    lines = f.read_text().splitlines()
    lines[99] = lines[99].rsplit(",", 1)[0]              # one peak missing on line 100
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataValidationError) as err:
        import_text_recordings(str(f), tmp_path / "s.h5", TextImportConfig(**base, delimiter=r"\s*[:,]\s*"))
    assert str(err.value) == f"file '{f}': recording 'S01-T003': line 100 has 9 fields, expected 10 (the widest row)"
    lines[99] = "xx" + lines[98][2:]                     # a time stamp the format does not read
    f.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataValidationError, match=r"recording 'S01-T003': field '0': line 100: time 'xx-15-00.490000' does not match format"):
        import_text_recordings(str(f), tmp_path / "s.h5", TextImportConfig(**base, delimiter=r"\s*[:,]\s*"))
    with pytest.raises(DataValidationError, match=r"line 100 does not match line_pattern"):
        import_text_recordings(str(f), tmp_path / "s.h5", TextImportConfig(**base, line_pattern=r"(?P<t>[\d-]+\.\d+):(?P<rest>.*)"))
    assert not (tmp_path / "s.h5").exists()


def test_the_channel_order_is_checked_against_the_bands(tmp_path):
    raw_log(tmp_path / "raw/S01_3.log")
    # the fibre-major log declared segment-major: "fibre 1" would be three gratings at 1535 nm
    with pytest.raises(DataValidationError, match=r"field 'fbg': the gratings of fibre 1 as channel_order segment_major reads them "
                                                  r"\('f1s1' 153\d.\d+ nm, 'f2s1' 153\d.\d+ nm, 'f3s1' 153\d.\d+ nm\) lie within 0.5 nm.*"
                                                  r"importer.text.channel_order=fibre_major"):
        import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper", "importer.text.channel_order=segment_major")))
    # with the columns listed segment-major, segment_major is right
    store = open_store(import_from_config(compose_cfg("import", raw_overrides(
        tmp_path, "importer.text.calibration=paper", "importer.text.channel_order=segment_major",
        f"importer.text.columns.fbg=[{','.join(SEGMENT_MAJOR_FBG)}]", "importer.text.segment_bands_nm=[[1530,1540],[1540,1550],[1550,1560]]"))))
    np.testing.assert_allclose(store.read("S01-T003", "force"), applied_force(400), atol=0.05)
    with pytest.raises(DataValidationError, match=r"column 'f1s2' read as segment II fibre 1 .* outside segment II's band \[1550, 1560\] nm"):
        import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper",
                                                               "importer.text.segment_bands_nm=[[1530,1540],[1550,1560]]")))
    pm = tmp_path / "pm/S01_3.log"                      # the same log in pm, read as nm
    pm.parent.mkdir()
    pm.write_text("\n".join(line.split(": ")[0] + ": " + " , ".join(f"{float(v) * 1000:.3f}" for v in line.split(": ")[1].split(" , "))
                            for line in (tmp_path / "raw/S01_3.log").read_text().splitlines()) + "\n")
    with pytest.raises(DataValidationError, match=r"column 'f1s1' \(segment I fibre 1\) reads 1.535e\+06 nm, not an FBG wavelength.*wavelength_unit \(nm\)"):
        import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper", files="pm/*.log")))


def test_a_clock_that_passes_midnight_is_named_as_such(tmp_path, caplog):
    raw_log(tmp_path / "raw/S01_3.log", start="23-59-59.500000")       # 100 samples before midnight, 300 after
    with caplog.at_level(logging.WARNING):
        store = open_store(import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper"))))
    t = store.read("S01-T003", "time")
    np.testing.assert_allclose(np.diff(t), 1 / RATE, atol=1e-6)
    assert store.manifest.iloc[0]["midnight_wraps"] == 1
    assert "line 101: the time of day passes midnight ('23-59-59.995000' -> '00-00-00.000000'): read as the next day" in caplog.text
    # a clock that steps back elsewhere is an error, not a midnight
    lines = (tmp_path / "raw/S01_3.log").read_text().splitlines()
    lines[50] = lines[10]
    (tmp_path / "raw/S01_3.log").write_text("\n".join(lines) + "\n")
    with pytest.raises(DataValidationError, match=r"line 51: timestamps not strictly increasing \('23-59-59.550000' after '23-59-59.745000'"):
        import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper")))


def test_a_reference_window_longer_than_the_recording_is_refused(tmp_path):
    raw_log(tmp_path / "raw/S01_3.log", n=150)
    with pytest.raises(DataValidationError, match=r"field 'reference_samples': the reference window \(reference_samples\) of 200 samples is "
                                                  r"longer than the recording, 150 samples \(0.745 s\)"):
        import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper", "importer.text.reference_samples=200")))
    with pytest.raises(ValueError, match=r"reference_samples 0: a whole number of samples, at least 1"):
        TextImportConfig(columns={"time": 0}, reference_samples=0)


def test_a_recording_cut_off_mid_line(tmp_path, caplog):
    f = raw_log(tmp_path / "raw/S01_3.log")
    f.write_text(f.read_text() + "10-15-02.000000: 1535.01, 1545.0")     # the logger stopped mid-line
    with pytest.raises(DataValidationError, match=r"line 401 \(the last, without a line end\) has 3 fields, expected 10: the recording was cut off"):
        import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper")))
    with caplog.at_level(logging.WARNING):
        store = open_store(import_from_config(compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper",
                                                                                  "importer.text.allow_truncated_last_line=true"))))
    assert len(store.read("S01-T003", "time")) == 400 and store.manifest.iloc[0]["dropped_last_line"] == 401
    assert "line 401 (the last, without a line end) has 3 fields, expected 10: dropped" in caplog.text


def test_defaults_are_set_without_plus_and_stay_out_of_the_id(tmp_path):
    raw_log(tmp_path / "raw/trial_1.log")
    raw_log(tmp_path / "raw/trial_2.log")
    c = compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper", "importer.text.filename_pattern='trial_(?P<trial>\\d+)'",
                                            "importer.text.defaults.user=S07", "importer.text.defaults.speed=slow"))
    store = open_store(import_from_config(c))
    man = store.manifest.set_index("recording_id")
    assert sorted(man.index) == ["T001", "T002"]                     # a folder of one user's trials: the default is a column
    assert set(man["user"]) == {"S07"} and set(man["speed"]) == {"slow"} and set(man["condition"]) == {"C0"}
    c = compose_cfg("import", raw_overrides(tmp_path, "importer.text.calibration=paper", "importer.text.filename_pattern='trial_(?P<trial>\\d+)'",
                                            "importer.text.defaults.user=S07", "importer.text.id_format='{user}-T{trial:03d}'"))
    assert sorted(open_store(import_from_config(c)).recording_ids) == ["S07-T001", "S07-T002"]   # on request, by id_format


# the raw-interrogator command of docs/importing.md (moved there from the README), word for word but for the paths
README_RAW = """'importer.files=raw/scleral/*.log' importer.out=data/scleral_raw.h5 \\
    'importer.text.delimiter="\\s*[:,]\\s*"' importer.text.header=false 'importer.text.time_format="%H-%M-%S.%f"' \\
    'importer.text.column_names=[time,f1s1,f1s2,f1s3,f2s1,f2s2,f2s3,f3s1,f3s2,f3s3]' importer.text.channel_order=fibre_major \\
    'importer.text.columns.fbg=[f1s1,f1s2,f1s3,f2s1,f2s2,f2s3,f3s1,f3s2,f3s3]' importer.text.calibration=raw/scleral/tool7.yaml"""


def test_the_readme_raw_interrogator_command(tmp_path):
    readme = (Path(__file__).resolve().parents[3] / "docs" / "importing.md").read_text()
    assert README_RAW in readme
    raw_log(tmp_path / "raw/scleral/S02_1.log")
    (tmp_path / "raw/scleral/tool7.yaml").write_text(yaml.safe_dump({"k_one": FBGCalibration().k_one.tolist(),
                                                                       "k_two": FBGCalibration().k_two.tolist(), "delta_l_mm": 4.0}))
    words = [w.replace("raw/scleral/", f"{tmp_path}/raw/scleral/").replace("data/", f"{tmp_path}/") for w in shlex.split(README_RAW.replace("\\\n", " "))]
    words.append("importer.text.reference_samples=40")      # the synthetic log's unloaded stretch (the default 200 is 1 s)
    store = open_store(import_from_config(compose_cfg("import", words)))
    np.testing.assert_allclose(store.read("S02-T001", "force"), applied_force(400), atol=0.05)
    assert "tool7.yaml (sha256 " in store.manifest.iloc[0]["calibration"]
