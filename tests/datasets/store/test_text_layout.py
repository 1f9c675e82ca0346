"""Issue 22, item 4 (and the layout half of 6): the shared text reader on files written the way
instruments write them: a last line cut off mid-line (refused with its line number, or dropped with a
warning), line numbers as an editor counts them, ``column_names`` for a headerless file, a lone
closing ``}`` through ``strip_trailing``, a regular-expression delimiter or a ``line_pattern``, and a
time of day that passes midnight. Every file is written here."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from core.errors import DataValidationError
from datasets.store.tabular import DelimitedTable, TextFormat


def write(path, text: str, newline: str = "\n"):
    path.write_bytes(text.replace("\n", newline).encode())
    return path


def test_a_last_line_cut_off_mid_line_is_refused_or_dropped(tmp_path, caplog):
    text = "# logger\ntime,fx,fy\n0.0,1,2\n0.1,2,3\n0.2,3"   # no line end: the recording stopped mid-line
    for newline in ("\n", "\r\n", "\r"):                      # line 5 in every line-end convention
        f = write(tmp_path / "cut.csv", text, newline)
        with pytest.raises(DataValidationError) as err:
            DelimitedTable(f, "r1")
        assert str(err.value) == (f"file '{f}': recording 'r1': line 5 (the last, without a line end) has 2 fields, expected 3: "
                                  "the recording was cut off mid-line; set allow_truncated_last_line to drop that line")
    with caplog.at_level(logging.WARNING):
        t = DelimitedTable(f, "r1", fmt=TextFormat(allow_truncated_last_line=True))
    assert len(t) == 2 and t.dropped_line == 5 and "line 5 (the last, without a line end) has 2 fields, expected 3: dropped" in caplog.text
    # cut right after a delimiter: an empty last field is the same cut
    with pytest.raises(DataValidationError, match="line 5 .* cut off mid-line"):
        DelimitedTable(write(tmp_path / "cut2.csv", "# logger\ntime,fx,fy\n0.0,1,2\n0.1,2,3\n0.2,3,"), "r1")
    # a complete last line without a line end is kept (many tools write none); a short row that ends its line is a short row
    assert len(DelimitedTable(write(tmp_path / "ok.csv", "time,fx,fy\n0.0,1,2\n0.1,2,3"), "r1")) == 2
    with pytest.raises(DataValidationError, match=r"line 3 has 2 fields, expected 3 \(the header's columns\)$"):
        DelimitedTable(write(tmp_path / "short.csv", "time,fx,fy\n0.0,1,2\n0.1,2\n"), "r1", fmt=TextFormat(allow_truncated_last_line=True))
    # headerless: expected = the other rows' width
    with pytest.raises(DataValidationError, match=r"line 3 \(the last, without a line end\) has 1 field, expected 3"):
        DelimitedTable(write(tmp_path / "bare.txt", "0.0 1 2\n0.1 2 3\n0.2"), "r1", fmt=TextFormat(delimiter="whitespace", header=False))


def test_line_numbers_count_crlf_as_one_line(tmp_path):
    for newline in ("\n", "\r\n", "\r"):
        f = write(tmp_path / "n.csv", "\n# c\ntime,fz\n0,1\n\n1,x\n", newline)
        with pytest.raises(DataValidationError, match=r"field 'fz': line 6: value 'x' is not a finite number"):
            DelimitedTable(f, "r").numeric("fz", "force")
    # a CR CR LF (a lone CR before the pair) is two line ends, as an editor shows it
    f = tmp_path / "crcrlf.csv"
    f.write_bytes(b"time,fz\r\r\n0,1\r\r\n1,x\r\r\n")
    with pytest.raises(DataValidationError, match="line 5: value 'x'"):
        DelimitedTable(f, "r").numeric("fz", "force")


def test_column_names_for_a_headerless_file(tmp_path):
    f = write(tmp_path / "bare.txt", "0.0 1.0 2.0\n0.5 3.0 4.0\n")
    t = DelimitedTable(f, "r", fmt=TextFormat(delimiter="whitespace", header=False, column_names=("time", "fx", "fy")))
    np.testing.assert_array_equal(t.numeric("fy", "force"), [2.0, 4.0])
    assert t.has("fx") and t.has(0) and t.columns == ["time", "fx", "fy"]
    with pytest.raises(DataValidationError, match=r"line 1 has 3 fields, expected 2 \(column_names\)"):
        DelimitedTable(f, "r", fmt=TextFormat(delimiter="whitespace", header=False, column_names=("time", "fx")))
    # with a header line they replace its names (as many)
    h = write(tmp_path / "h.csv", "Zeit,Kraft X\n0,1\n1,2\n")
    assert DelimitedTable(h, "r", fmt=TextFormat(column_names=["time", "fx"])).columns == ["time", "fx"]
    with pytest.raises(DataValidationError, match=r"line 1: the header has 2 columns, column_names 3"):
        DelimitedTable(h, "r", fmt=TextFormat(column_names=["time", "fx", "fy"]))
    with pytest.raises(ValueError, match="distinct, non-empty names"):
        TextFormat(header=False, column_names=("a", "a"))


def test_a_lone_closing_brace_on_the_last_line_goes_with_strip_trailing(tmp_path):
    f = write(tmp_path / "b.txt", "time,fz\\\n0.0,1.5 \\\n0.1,2.5\\\n}\n", newline="\r\n")
    with pytest.raises(DataValidationError, match=r"line 4 has 1 fields, expected 2"):
        DelimitedTable(f, "b", fmt=TextFormat(strip_trailing="\\"))
    t = DelimitedTable(f, "b", fmt=TextFormat(strip_trailing="\\}"))
    np.testing.assert_array_equal(t.numeric("fz", "force"), [1.5, 2.5])
    g = write(tmp_path / "c.txt", "time,fz\n0.0,1.5 \\ }\n")     # blanks between the stripped characters
    assert DelimitedTable(g, "c", fmt=TextFormat(strip_trailing="\\}")).numeric("fz", "f").tolist() == [1.5]


def test_a_regular_expression_delimiter_and_its_errors(tmp_path):
    f = write(tmp_path / "raw.log", "12-03-04.100000: 1535.1, 1545.2 , 1555.3\n12-03-04.105000:1535.2,1545.3 ,1555.4\n")
    t = DelimitedTable(f, "r", fmt=TextFormat(delimiter=r"\s*[:,]\s*", header=False))
    assert t.table.iloc[0].tolist() == ["12-03-04.100000", "1535.1", "1545.2", "1555.3"]
    np.testing.assert_allclose(t.time_seconds(0, "%H-%M-%S.%f"), [0.0, 0.005])
    for bad, words in (("[:,", "is not a valid regular expression"), ("(:|,)", "may not capture"), (r"\s*", "matches an empty string"),
                       ("", "give one character")):
        with pytest.raises(ValueError, match=words):
            TextFormat(delimiter=bad)
    assert TextFormat.from_config({"delimiter": "whitespace"}).splits_by_regex is False
    assert TextFormat(delimiter=";").splits_by_regex is False


def test_a_line_pattern_names_the_columns(tmp_path):
    f = write(tmp_path / "p.log", "Time: wavelengths\nt=0.000 F=1.5\nt=0.010 F=2.5\n")
    fmt = TextFormat(line_pattern=r"t=(?P<time>[\d.]+)\s+F=(?P<fz>[-\d.]+)")
    t = DelimitedTable(f, "r", fmt=fmt)                       # header true: the first line, not matching, is a header
    assert t.columns == ["time", "fz"] and t.numeric("fz", "f").tolist() == [1.5, 2.5] and t.line(0) == 2
    with pytest.raises(DataValidationError, match=r"line 1 does not match line_pattern .*: 'Time: wavelengths'"):
        DelimitedTable(f, "r", fmt=TextFormat(header=False, line_pattern=fmt.line_pattern))
    with pytest.raises(DataValidationError, match=r"line 4 \(the last, without a line end\) does not match line_pattern"):
        DelimitedTable(write(tmp_path / "q.log", "t=0.000 F=1.5\nt=0.010 F=2.5\nt=0.020 F=3\nt=0.0"), "r", fmt=fmt)
    with pytest.raises(ValueError, match="has no named group"):
        TextFormat(line_pattern=r"(\S+)")
    with pytest.raises(ValueError, match="both name the columns"):
        TextFormat(line_pattern=r"(?P<a>\S+)", column_names=("a",))
    assert TextFormat.from_config({"line_pattern": r"(?P<a>\S+)", "allow_truncated_last_line": 1}) == TextFormat(
        line_pattern=r"(?P<a>\S+)", allow_truncated_last_line=True)


def test_a_time_of_day_that_passes_midnight(tmp_path, caplog):
    f = write(tmp_path / "m.csv", "clock,fz\n23:59:59.990,1\n23:59:59.995,1\n00:00:00.000,1\n00:00:00.005,1\n")
    t = DelimitedTable(f, "r")
    with caplog.at_level(logging.WARNING):
        np.testing.assert_allclose(t.time_seconds("clock", "%H:%M:%S.%f"), [0.0, 0.005, 0.010, 0.015], atol=1e-9)
    assert t.midnight_wraps == [4] and "line 4: the time of day passes midnight ('23:59:59.995' -> '00:00:00.000')" in caplog.text
    # with a date in the format the date says it: a step back is time running backwards
    d = write(tmp_path / "d.csv", "clock,fz\n2026-01-01 23:59:59.995,1\n2026-01-01 00:00:00.000,1\n")
    with pytest.raises(DataValidationError, match=r"line 3: timestamps not strictly increasing"):
        DelimitedTable(d, "r").time_seconds("clock", "%Y-%m-%d %H:%M:%S.%f")
    # a step back of hours is no midnight
    h = write(tmp_path / "h.csv", "clock,fz\n22:00:00.000,1\n00:30:00.000,1\n")
    with pytest.raises(DataValidationError, match=r"line 3: timestamps not strictly increasing \('00:30:00.000' after '22:00:00.000' on line 2\)"):
        DelimitedTable(h, "r").time_seconds("clock", "%H:%M:%S.%f")
