"""The scleral importer on the shared text import: instrument text (blank first line, CRLF, trailing
backslashes, whitespace), a list of globs with excludes, file-name fields as manifest columns, and
duplicate ids that name both source files; wired from conf/importer/scleral_text.yaml."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from omegaconf import OmegaConf

from datasets.scleral.importer import TextImportConfig, import_from_config, import_text_recordings
from datasets.store import DataValidationError, open_store
from tests.conftest import compose_cfg

FORCE = np.array([[1.5, -2.0], [2.5, -1.0], [4.0, 0.5], [3.0, 1.0]])  # mN, four samples 10 ms apart


def force_log(path: Path, scale: float = 1.0) -> Path:
    """A small force log: time in s, Fx, Fy (``scale`` x mN), comma separated."""
    rows = "\n".join(f"{0.01 * i:.2f},{fx * scale:g},{fy * scale:g}" for i, (fx, fy) in enumerate(FORCE))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("t,fx,fy\n" + rows + "\n")
    return path


def cfg(**kw) -> TextImportConfig:
    return TextImportConfig(**{"columns": {"time": "t", "force": ["fx", "fy"]}, **kw})


def ids(path: Path) -> list[str]:
    return sorted(open_store(path).recording_ids)


def test_instrument_text_imports_with_the_right_options(tmp_path):
    # blank first line, a comment, CRLF line ends, blank separated columns and a trailing backslash on every line
    lines = ["", "# FBG interrogator v3, 100 Hz", "t  fx\tfy\\"] + [f"{0.01 * i:.2f} {fx:g}\t {fy:g}\\" for i, (fx, fy) in enumerate(FORCE)]
    f = tmp_path / "S01_4.txt"
    f.write_bytes(("\r\n".join(lines) + "\r\n").encode())
    with pytest.raises(DataValidationError, match=r"column 't' for 'time' not found; columns: \['t  fx\\tfy\\\\'\]"):
        import_text_recordings(str(f), tmp_path / "a.h5", cfg())  # with the default comma: one field per line
    with pytest.raises(DataValidationError, match=r"column 'fy' for 'force' not found; columns: \['t', 'fx', 'fy\\\\'\]"):
        import_text_recordings(str(f), tmp_path / "a.h5", cfg(delimiter="whitespace"))  # the backslash spoils the last name
    store = open_store(import_text_recordings(str(f), tmp_path / "a.h5", cfg(delimiter="whitespace", strip_trailing="\\")))
    np.testing.assert_allclose(store.read("S01-T004", "force"), FORCE, rtol=1e-6)
    np.testing.assert_allclose(store.read("S01-T004", "time"), [0.0, 0.01, 0.02, 0.03], atol=1e-12)
    assert store.manifest.iloc[0]["sample_rate_hz"] == pytest.approx(100.0)


def test_a_list_of_globs_with_excludes(tmp_path):
    for name in ("a/S01_1.csv", "a/S01_2.csv", "a/S01_9_calib.csv", "b/S02_1.txt", "b/notes.csv"):
        force_log(tmp_path / name)
    store = import_text_recordings([str(tmp_path / "a/*.csv"), str(tmp_path / "b/*.txt")], tmp_path / "s.h5", cfg(),
                                   exclude=["*_calib*"])
    assert ids(store) == ["S01-T001", "S01-T002", "S02-T001"]
    assert sorted(Path(s).name for s in open_store(store).manifest["source"]) == ["S01_1.csv", "S01_2.csv", "S02_1.txt"]
    with pytest.raises(DataValidationError, match=r"3 matched, all excluded by \['\*S01\*'\]"):
        import_text_recordings(str(tmp_path / "a/*.csv"), tmp_path / "t.h5", cfg(), exclude="*S01*")
    with pytest.raises(DataValidationError, match="no such file"):
        import_text_recordings([str(tmp_path / "a/S01_1.csv"), str(tmp_path / "a/S01_7.csv")], tmp_path / "t.h5", cfg())
    assert not (tmp_path / "t.h5").exists()


def test_file_name_fields_become_manifest_columns(tmp_path):
    for name in ("S01_1_fast_C1.csv", "S01_1_slow_C1.csv", "S02_3_slow_C2.csv"):
        force_log(tmp_path / "raw" / name)
    pattern = r"(?P<user>S\d+)_(?P<trial>\d+)_(?P<speed>[a-z]+)_(?P<condition>C\d)"
    store = open_store(import_text_recordings(str(tmp_path / "raw/*.csv"), tmp_path / "s.h5", cfg(filename_pattern=pattern)))
    man = store.manifest.set_index("recording_id")
    # every named group is a column; the id carries the groups beyond user and trial, so the two speeds stay apart
    assert sorted(man.index) == ["S01-T001-fast-C1", "S01-T001-slow-C1", "S02-T003-slow-C2"]
    assert man.loc["S02-T003-slow-C2", ["user", "trial", "speed", "condition"]].tolist() == ["S02", 3, "slow", "C2"]
    assert list(man["condition"]) == ["C1", "C1", "C2"]  # the file name's condition over the default C0
    custom = import_text_recordings(str(tmp_path / "raw/*.csv"), tmp_path / "c.h5", cfg(filename_pattern=pattern, id_format="{user}.{speed}.{trial}"))
    assert ids(custom) == ["S01.fast.1", "S01.slow.1", "S02.slow.3"]
    with pytest.raises(DataValidationError, match="holds '/'"):
        import_text_recordings(str(tmp_path / "raw/*.csv"), tmp_path / "d.h5", cfg(filename_pattern=pattern, id_format="{user}/{trial}"))
    force_log(tmp_path / "bad" / "S01_x.csv")
    with pytest.raises(DataValidationError, match=r"trial 'x' from the file name is not an integer"):
        import_text_recordings(str(tmp_path / "bad/*.csv"), tmp_path / "b.h5", cfg(filename_pattern=r"(?P<user>S\d+)_(?P<trial>\w+)"))


def test_duplicate_ids_name_both_source_files(tmp_path):
    first, second = force_log(tmp_path / "S01_3_fast.csv"), force_log(tmp_path / "S01_3_slow.csv")
    with pytest.raises(DataValidationError) as err:  # the default pattern has no speed field: both are S01-T003
        import_text_recordings(str(tmp_path / "*.csv"), tmp_path / "s.h5", cfg())
    msg = str(err.value)
    assert err.value.recording == "S01-T003" and str(first) in msg and str(second) in msg and "s.h5" not in msg
    assert not (tmp_path / "s.h5").exists()


def test_import_from_the_config_file(tmp_path):
    force_log(tmp_path / "raw/U3_1.csv", scale=1e-3)  # N in the file
    force_log(tmp_path / "raw/U3_2.csv", scale=1e-3)
    force_log(tmp_path / "raw/old/U3_1.csv", scale=1e-3)
    c = compose_cfg("import", [f"importer.files=[{tmp_path}/raw/*.csv,{tmp_path}/raw/old/*.csv]", "importer.exclude=[*/old/*]",
                               f"importer.out={tmp_path}/lab.h5", "importer.text.columns.time=t",
                               "~importer.text.columns.fbg", "+importer.text.columns.force=[fx,fy]",
                               "importer.text.force_unit_scale=1000"])
    assert OmegaConf.select(c, "importer.text.strip_trailing") == "" and c.importer.text.comment == "#" and c.importer.exclude == ["*/old/*"]
    store = open_store(import_from_config(c))
    assert store.recording_ids == ["U3-T001", "U3-T002"]
    np.testing.assert_allclose(store.read("U3-T002", "force"), FORCE, rtol=1e-5)
    assert store.attrs("U3-T001", "force")["rate_hz"] == pytest.approx(100.0)


def test_unknown_setting_is_refused():
    with pytest.raises(KeyError, match=r"importer.text.\['delimeter'\]; valid: columns, delimiter"):
        TextImportConfig.from_config({"columns": {"time": 0}, "delimeter": ";"})
