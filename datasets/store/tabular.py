"""Delimited text as importers read it, as instruments write it: blank and comment lines skipped,
CR / CRLF line ends (a CR LF pair is one line, as an editor counts it), characters stripped from the
end of every line (a trailing backslash, a lone closing ``}`` on the last line), whitespace or a
regular expression as a delimiter, or a ``line_pattern`` whose named groups are the columns;
columns chosen by name (the header's, or ``column_names`` for a headerless file) or 0-based index,
numbers checked, every error naming the file, the recording, the column and the file's own line
number (a short row: "line N has K fields, expected M"). A final line cut off mid-line (no line end,
too few fields) is refused, or dropped with a warning under ``allow_truncated_last_line``; a time
of day that passes midnight is read as the next day (and logged), not as time running backwards."""

from __future__ import annotations

import csv
import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from core.errors import ConfigError, DataValidationError, UnknownNameError

log = logging.getLogger(__name__)

TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
WHITESPACE = ("whitespace", r"\s+", " ")  # delimiters meaning "runs of spaces / tabs"
FORMAT_KEYS = ("delimiter", "header", "comment", "strip_trailing", "line_pattern", "column_names", "allow_truncated_last_line")
# strftime directives that fix the day: a clock format without any is a time of day, which wraps at midnight
_DATE_DIRECTIVES = re.compile(r"%[djmyYbBcxGUWs]")
_DAY_S = 86400.0
_MAX_MIDNIGHT_GAP_S = 3600.0  # a step back of nearly 24 h is a midnight only if the clock went on within an hour


def _regex(pattern: str, setting: str, note: str = "") -> re.Pattern:
    try:
        return re.compile(pattern)
    except re.error as exc:
        raise ConfigError(f"text setting {setting} {pattern!r} is not a valid regular expression: {exc}{note}") from None


@dataclass(frozen=True)
class TextFormat:
    """How a lab's text files are laid out (an importer's ``text`` settings).

    ``delimiter``: one character; 'whitespace' (runs of blanks / tabs); or, when longer than one
    character, a regular expression (as pandas reads ``sep``), e.g. ``\\s*[:,]\\s*`` for
    ``12-03-04.123456: 1535.1, 1545.2``; no quoting then, and groups must be non-capturing ``(?:...)``.
    ``comment``: lines starting with it (after leading blanks) are skipped, None keeps every line.
    ``strip_trailing``: characters removed from the end of every line (any of them, in any order,
    blanks between them too), e.g. ``\\`` for a trailing backslash or ``\\}`` for that and a lone
    closing ``}`` on the last line (a line left empty is skipped). ``header``: the first kept line
    names the columns. ``column_names``: the names of the columns of a headerless file (with
    ``header`` true they replace the header line's names, as many). ``line_pattern``: a regular
    expression every kept line must match in full; its named groups are the columns, in order
    (with ``header`` true a first line that does not match is a header line and skipped).
    ``allow_truncated_last_line``: a last line without a line end that has too few fields (a
    recording cut off mid-line) is dropped with a warning instead of refused. A last line without a
    line end that is complete is kept: many tools write no final line end."""

    delimiter: str = ","
    header: bool = True
    comment: str | None = "#"
    strip_trailing: str = ""
    line_pattern: str | None = None
    column_names: tuple[str, ...] | None = None
    allow_truncated_last_line: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.delimiter, str) or not self.delimiter:
            raise ConfigError(f"text setting delimiter {self.delimiter!r}: give one character, 'whitespace', or a regular expression")
        if self.splits_by_regex:   # a delimiter of more than one character is a regular expression, as pandas reads sep
            regex = _regex(self.delimiter, "delimiter", " (a delimiter of more than one character is a regular expression)")
            if regex.groups:
                raise ConfigError(f"text setting delimiter {self.delimiter!r}: a regular expression delimiter may not capture; "
                                 "write its groups as (?:...)")
            if regex.fullmatch(""):
                raise ConfigError(f"text setting delimiter {self.delimiter!r} (more than one character: a regular expression) matches an "
                                 "empty string: it must match at least one character (escape special ones, e.g. \\|\\| for ||)")
        if self.line_pattern is not None:
            regex = _regex(self.line_pattern, "line_pattern")
            if not regex.groupindex:
                raise ConfigError(f"text setting line_pattern {self.line_pattern!r} has no named group: name each column, "
                                 "e.g. (?P<time>\\S+)")
            if self.column_names is not None:
                raise ConfigError("text settings line_pattern and column_names both name the columns: give one of them")
        if self.column_names is not None:
            names = tuple(str(c).strip() for c in ([self.column_names] if isinstance(self.column_names, str) else self.column_names))
            if not names or not all(names) or len(set(names)) != len(names):
                raise ConfigError(f"text setting column_names {list(names)}: give distinct, non-empty names")
            object.__setattr__(self, "column_names", names)

    @property
    def splits_by_regex(self) -> bool:
        return len(self.delimiter) > 1 and self.delimiter not in WHITESPACE

    @property
    def named(self) -> bool:
        """Whether the columns have names (a header, ``column_names`` or ``line_pattern``'s groups)."""
        return bool(self.header or self.column_names or self.line_pattern)

    @classmethod
    def from_config(cls, cfg: Any, **defaults: Any) -> "TextFormat":
        """From a config node / dict with any of the ``FORMAT_KEYS`` (missing ones from ``defaults``, then the class)."""
        get = cfg.get if cfg is not None else (lambda k, d=None: d)
        kw = {k: get(k, defaults.get(k, getattr(cls, k))) for k in FORMAT_KEYS}
        kw["strip_trailing"] = kw["strip_trailing"] or ""
        kw["allow_truncated_last_line"] = bool(kw["allow_truncated_last_line"])
        if kw["column_names"] is not None and not isinstance(kw["column_names"], str):
            kw["column_names"] = tuple(kw["column_names"])
        return cls(**kw)


def _strip_end(line: str, chars: str) -> str:
    """``line`` without any trailing run of ``chars`` and blanks."""
    while True:
        shorter = line.rstrip().rstrip(chars)
        if shorter == line:
            return line
        line = shorter


@dataclass
class _Rows:
    rows: list[list[str]]
    numbers: list[int]
    open_end: bool          # the last kept row is the file's last line and has no line end
    unmatched: list[bool]   # line_pattern: the row did not match (kept as the raw line)


def _read_rows(path: Path, rec_id: str, fmt: TextFormat) -> _Rows:
    try:
        raw = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataValidationError(str(path), f"not UTF-8 text: {exc}", rec_id) from exc
    except OSError as exc:
        raise DataValidationError(str(path), f"cannot read file: {exc}", rec_id) from exc
    text = raw.replace("\r\n", "\n").replace("\r", "\n")   # CR LF is one line end, a lone CR another
    lines = text.split("\n")
    ends_open = not text.endswith("\n")
    if not ends_open:
        lines = lines[:-1]
    rows, numbers, unmatched = [], [], []
    open_end = False
    if fmt.splits_by_regex:
        splitter = re.compile(fmt.delimiter)
    elif fmt.delimiter in WHITESPACE:
        splitter = re.compile(r"[ \t]+")
    else:
        splitter = None
    pattern = re.compile(fmt.line_pattern) if fmt.line_pattern else None
    for n, line in enumerate(lines, start=1):
        if fmt.strip_trailing:
            line = _strip_end(line, fmt.strip_trailing)
        text_line = line.strip()
        if not text_line or (fmt.comment and text_line.startswith(fmt.comment)):
            continue
        if pattern is not None:
            m = pattern.fullmatch(text_line)
            fields = [m.group(g) or "" for g in pattern.groupindex] if m else [text_line]
            unmatched.append(m is None)
        elif splitter is not None:
            fields = splitter.split(text_line)
            unmatched.append(False)
        else:
            try:
                fields = next(csv.reader([line], delimiter=fmt.delimiter, skipinitialspace=True))
            except csv.Error as exc:
                raise DataValidationError(str(path), f"line {n}: cannot parse delimited text: {exc}", rec_id) from exc
            unmatched.append(False)
        rows.append([f.strip() for f in fields])
        numbers.append(n)
        open_end = ends_open and n == len(lines)
    return _Rows(rows, numbers, open_end, unmatched)


def read_text_rows(path: Path, rec_id: str, fmt: TextFormat) -> tuple[list[list[str]], list[int]]:
    """The kept rows of a text file split into fields, and each row's 1-based line number in the file."""
    got = _read_rows(path, rec_id, fmt)
    return got.rows, got.numbers


class DelimitedTable:
    """One text file. ``header``: the first kept line holds column names; otherwise columns are
    indices, or the names of ``column_names`` / ``line_pattern``. ``fmt`` (a ``TextFormat``)
    overrides ``delimiter`` / ``header`` when given. ``dropped_line``: the line number of a
    truncated last line dropped under ``allow_truncated_last_line`` (else None); ``midnight_wraps``:
    the line numbers where a time of day passed midnight (filled by ``time_seconds``)."""

    def __init__(self, path: str | Path, rec_id: str, delimiter: str = ",", header: bool = True, fmt: TextFormat | None = None) -> None:
        fmt = fmt or TextFormat(delimiter=delimiter, header=header)
        self.path, self.rec_id, self.format = Path(path), rec_id, fmt
        self.header = fmt.named     # columns are names (else 0-based indices)
        self.dropped_line: int | None = None
        self.midnight_wraps: list[int] = []
        got = _read_rows(self.path, rec_id, fmt)
        rows, numbers, unmatched = got.rows, got.numbers, got.unmatched
        header_line = None
        if fmt.line_pattern:
            names: list[Any] = list(re.compile(fmt.line_pattern).groupindex)
            if fmt.header and rows and unmatched[0]:
                header_line, rows, numbers, unmatched = numbers[0], rows[1:], numbers[1:], unmatched[1:]
        elif fmt.header:
            if not rows:
                raise DataValidationError(str(self.path), "file is empty: no header line", rec_id)
            names, header_line, rows, numbers = rows[0], numbers[0], rows[1:], numbers[1:]
            unmatched = unmatched[1:]
            if fmt.column_names:
                if len(fmt.column_names) != len(names):
                    raise DataValidationError(str(self.path), f"line {header_line}: the header has {len(names)} columns, column_names "
                                              f"{len(fmt.column_names)} {list(fmt.column_names)}", rec_id, "column_names")
                names = list(fmt.column_names)
        elif fmt.column_names:
            names = list(fmt.column_names)
        else:
            body = rows[:-1] if got.open_end and len(rows) > 1 else rows
            names = list(range(max((len(r) for r in body), default=0)))
        if rows and got.open_end and self._truncated(rows[-1], len(names), unmatched[-1]):
            n, k = numbers[-1], len(rows[-1])
            what = "does not match line_pattern" if fmt.line_pattern else f"has {k} field{'s' if k != 1 else ''}, expected {len(names)}"
            if not fmt.allow_truncated_last_line:
                raise DataValidationError(str(self.path), f"line {n} (the last, without a line end) {what}: the recording was cut off "
                                          "mid-line; set allow_truncated_last_line to drop that line", rec_id)
            log.warning("file '%s': recording '%s': line %d (the last, without a line end) %s: dropped (allow_truncated_last_line)",
                        self.path, rec_id, n, what)
            self.dropped_line = n
            rows, numbers, unmatched = rows[:-1], numbers[:-1], unmatched[:-1]
        if len(rows) == 0:
            raise DataValidationError(str(self.path), "file has no data rows", rec_id)
        for row, n, miss in zip(rows, numbers, unmatched, strict=True):
            if miss:
                shown = row[0] if len(row[0]) <= 60 else row[0][:57] + "..."
                raise DataValidationError(str(self.path), f"line {n} does not match line_pattern {fmt.line_pattern!r}: {shown!r}", rec_id)
            if len(row) != len(names):
                raise DataValidationError(
                    str(self.path), f"line {n} has {len(row)} fields, expected {len(names)}"
                    + (" (the header's columns)" if fmt.header and not fmt.column_names else " (column_names)" if fmt.column_names
                       else " (the widest row)")
                    + (f"; delimiter {fmt.delimiter!r}" if len(row) == 1 else ""), rec_id)
        if fmt.header and len(set(names)) != len(names):
            dup = sorted({c for c in names if names.count(c) > 1})
            raise DataValidationError(str(self.path), f"line {header_line}: duplicate column names {dup}", rec_id)
        self.table = pd.DataFrame(rows, columns=names, dtype=str)
        self.numbers = np.asarray(numbers)

    def _truncated(self, row: list[str], expected: int, unmatched: bool) -> bool:
        """A last line cut off mid-line: too few fields, an empty last field, or (line_pattern) no match."""
        if self.format.line_pattern:
            return unmatched
        return len(row) < expected or (len(row) == expected and expected > 1 and row[-1] == "")

    def __len__(self) -> int:
        return len(self.table)

    @property
    def columns(self) -> list[Any]:
        return list(self.table.columns)

    def has(self, ref: Any) -> bool:
        """Whether ``ref`` (a name, or a 0-based index) is a column; a name asked of a headerless
        table (columns are indices) is not one."""
        try:
            self._key(ref)
        except (KeyError, ValueError, TypeError):
            return False
        return True

    def _key(self, ref: Any):
        if self.header and isinstance(ref, int):
            if 0 <= ref < len(self.table.columns):
                return self.table.columns[ref]
            raise UnknownNameError(ref)
        key = ref if self.header else int(ref)
        if key not in self.table.columns:
            raise UnknownNameError(ref)
        return key

    def column(self, ref: Any, role: str) -> tuple[str, pd.Series]:
        """(column name, raw strings) of the column mapped to ``role``."""
        try:
            key = self._key(ref)
        except (KeyError, ValueError, TypeError):
            raise DataValidationError(
                str(self.path), f"column {ref!r} for '{role}' not found; columns: {list(self.table.columns)}", self.rec_id, str(ref)
            ) from None
        return str(key), self.table[key]

    def numeric(self, ref: Any, role: str) -> np.ndarray:
        """Finite float values of a column; the first bad cell is reported with its line number."""
        name, col = self.column(ref, role)
        values = pd.to_numeric(col, errors="coerce").to_numpy(dtype=float)
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argmax(bad))
            raise DataValidationError(str(self.path), f"line {self.line(i)}: value {col.iloc[i]!r} is not a finite number", self.rec_id, name)
        return values

    def time_seconds(self, ref: Any, time_format: str = "s") -> np.ndarray:
        """Seconds from the first sample, strictly increasing. ``time_format``: 's' | 'ms' | 'us'
        (numbers) or a strftime pattern such as '%H:%M:%S.%f'. A pattern without a date (a time of
        day) that steps back by nearly 24 h, the clock going on within an hour, passed midnight: the
        later samples are read as the next day, the line logged and kept in ``midnight_wraps``."""
        name, col = self.column(ref, "time")
        if time_format in TIME_SCALE:
            t = self.numeric(ref, "time") * TIME_SCALE[time_format]
        else:
            try:
                parsed = pd.to_datetime(col, format=time_format, errors="coerce")
            except (ValueError, TypeError) as exc:
                raise DataValidationError(str(self.path), f"time_format {time_format!r} is not a strftime pattern pandas reads: {exc}",
                                          self.rec_id, name) from None
            if parsed.isna().any():
                i = int(np.argmax(parsed.isna().to_numpy()))
                raise DataValidationError(str(self.path), f"line {self.line(i)}: time {col.iloc[i]!r} does not match format {time_format!r}", self.rec_id, name)
            t = (parsed - parsed.iloc[0]).dt.total_seconds().to_numpy()
            if not _DATE_DIRECTIVES.search(time_format):
                t = self._past_midnight(t, col, name)
        steps = np.diff(t)
        if (steps <= 0).any():
            i = int(np.argmax(steps <= 0)) + 1
            raise DataValidationError(str(self.path), f"line {self.line(i)}: timestamps not strictly increasing "
                                      f"({col.iloc[i]!r} after {col.iloc[i - 1]!r} on line {self.line(i - 1)})", self.rec_id, name)
        return t - t[0]

    def _past_midnight(self, t: np.ndarray, col: pd.Series, name: str) -> np.ndarray:
        steps = np.diff(t)
        wraps = np.flatnonzero((steps < 0) & (steps + _DAY_S > 0) & (steps + _DAY_S <= _MAX_MIDNIGHT_GAP_S)) + 1
        if not len(wraps):
            return t
        t = t.copy()
        for i in wraps:
            t[i:] += _DAY_S
            self.midnight_wraps.append(self.line(i))
            log.warning("file '%s': recording '%s': field '%s': line %d: the time of day passes midnight (%r -> %r): read as the next day",
                        self.path, self.rec_id, name, self.line(i), col.iloc[i - 1], col.iloc[i])
        return t

    def line(self, row: int) -> int:
        """File line number (1-based, counting skipped lines) of data row ``row``."""
        return int(self.numbers[row])
