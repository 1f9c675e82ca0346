"""The text import every importer shares, on files written the way instruments write them, the file
selection (globs, excludes), file-name fields, unique ids, and the command lines' error reports."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from core.errors import DataValidationError
from datasets.store.files import filename_fields, select_files, unique_ids
from datasets.store.tabular import DelimitedTable, TextFormat
from tests.conftest import ROOT


def write(path, text: str, newline: str = "\n"):
    path.write_bytes(text.replace("\n", newline).encode())
    return path


def test_instrument_text_blank_first_line_crlf_and_trailing_backslash(tmp_path):
    f = write(tmp_path / "a.txt", "\n# logger v2\ntime,fz\\\n0.0,1.5\\\n\n0.1,2.5\\\n", newline="\r\n")
    with pytest.raises(DataValidationError, match="column 'fz' for 'force' not found"):
        DelimitedTable(f, "a").numeric("fz", "force")  # without stripping, the backslash spoils the names and cells
    with pytest.raises(DataValidationError, match=r"line 4: value '1.5.+' is not a finite number"):
        DelimitedTable(f, "a").numeric(1, "force")
    t = DelimitedTable(f, "a", fmt=TextFormat(strip_trailing="\\"))
    np.testing.assert_array_equal(t.numeric("fz", "force"), [1.5, 2.5])
    assert [t.line(0), t.line(1)] == [4, 6]  # the file's own line numbers, skipped lines counted
    t_old_mac = DelimitedTable(write(tmp_path / "b.txt", "time,fz\n0,1\n1,2\n", newline="\r"), "b")
    np.testing.assert_array_equal(t_old_mac.time_seconds("time"), [0.0, 1.0])


def test_whitespace_delimiter_and_headerless_columns(tmp_path):
    f = write(tmp_path / "w.txt", "0.0  1.0\t2.0\n0.5 \t 3.0   4.0\n")
    t = DelimitedTable(f, "w", fmt=TextFormat(delimiter="whitespace", header=False))
    np.testing.assert_array_equal(t.numeric(2, "fy"), [2.0, 4.0])


def test_short_row_is_reported_as_a_short_row(tmp_path):
    f = write(tmp_path / "s.csv", "t,fx,fy\n0,1,2\n\n1,2\n")
    with pytest.raises(DataValidationError, match=r"recording 's': line 4 has 2 fields, expected 3"):
        DelimitedTable(f, "s")
    with pytest.raises(DataValidationError, match=r"line 2 has 1 fields, expected 3 \(the widest row\); delimiter ';'"):
        DelimitedTable(write(tmp_path / "d.csv", "t;fx;fy\n0,1,2\n"), "d", fmt=TextFormat(delimiter=";", header=False))


def test_has_answers_false_for_any_reference_that_is_not_a_column(tmp_path):
    """A name asked of a headerless table (its columns are indices) is not a column: False, not a ValueError."""
    (tmp_path / "bare.txt").write_text("0.0,1.0\n0.1,2.0\n")
    bare = DelimitedTable(tmp_path / "bare.txt", "r1", header=False)
    assert bare.has(0) and bare.has(1) and bare.has("1")
    assert not bare.has("time") and not bare.has(2) and not bare.has(None) and not bare.has(1.5j)
    with pytest.raises(DataValidationError, match=r"column 'time' for 'time' not found"):
        bare.column("time", "time")
    (tmp_path / "named.txt").write_text("time,fz\n0.0,1.0\n")
    named = DelimitedTable(tmp_path / "named.txt", "r1")
    assert named.has("fz") and named.has(1) and not named.has(5) and not named.has("fx")


def test_comment_lines_only_is_no_data(tmp_path):
    with pytest.raises(DataValidationError, match="no data rows"):
        DelimitedTable(write(tmp_path / "c.csv", "t,fx\n# nothing recorded\n"), "c")
    with pytest.raises(DataValidationError, match="duplicate column names \\['fx'\\]"):
        DelimitedTable(write(tmp_path / "dup.csv", "\nt,fx,fx\n0,1,2\n"), "dup")


def test_text_format_from_config():
    fmt = TextFormat.from_config({"delimiter": "whitespace", "strip_trailing": None})
    assert fmt == TextFormat(delimiter="whitespace", header=True, comment="#", strip_trailing="")


def test_select_files_globs_and_excludes(tmp_path):
    for name in ("a/op1_01.csv", "a/op1_02.csv", "a/op1_02_calib.csv", "b/op2_01.txt", "b/notes.md"):
        (tmp_path / name).parent.mkdir(exist_ok=True, parents=True)
        (tmp_path / name).write_text("x")
    files = select_files([f"{tmp_path}/a/*.csv", f"{tmp_path}/**/*.txt"], exclude=["*_calib.csv"])
    assert [f.relative_to(tmp_path).as_posix() for f in files] == ["a/op1_01.csv", "a/op1_02.csv", "b/op2_01.txt"]
    with pytest.raises(FileNotFoundError, match="all excluded"):
        select_files(f"{tmp_path}/a/*.csv", exclude="*.csv")
    with pytest.raises(FileNotFoundError, match="no files match"):
        select_files(f"{tmp_path}/none/*.csv")


def test_filename_fields_and_ids_name_both_files(tmp_path):
    fields = filename_fields(tmp_path / "op1_T120_fast_03.csv", r"(?P<operator>[^_]+)_(?P<tissue>T\d+)_(?P<speed>[a-z]+)_(?P<trial>\d+)")
    assert fields == {"operator": "op1", "tissue": "T120", "speed": "fast", "trial": "03"}
    with pytest.raises(ValueError, match="no group"):
        filename_fields("x.csv", r"(?P<a>x)", required=["operator"])
    with pytest.raises(DataValidationError, match="does not match"):
        filename_fields("zzz.csv", r"(?P<operator>op\d)_")
    with pytest.raises(DataValidationError, match=r"file '.*op1_3b.csv'.*'op1_3' is also made from '.*op1_3a.csv'"):
        unique_ids([("op1_3", "op1_3a.csv"), ("op2_1", "op2_1.csv"), ("op1_3", "op1_3b.csv")])


@pytest.mark.slow
def test_cli_data_error_prints_the_located_message_without_a_traceback(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    env.pop("HYDRA_FULL_ERROR", None)
    missing = tmp_path / "absent.h5"
    cmd = [sys.executable, "train.py", f"dataset.store={missing}", "dataset.simulate_if_missing=false", f"paths.root={tmp_path}",
           f"tracking.uri=sqlite:///{tmp_path}/mlflow.db", f"hydra.run.dir={tmp_path}/out"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1
    assert f"store {missing} does not exist" in out and "Traceback" not in out
    proc = subprocess.run(cmd, cwd=ROOT, env=dict(env, HYDRA_FULL_ERROR="1"), capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "Traceback" in proc.stdout + proc.stderr
