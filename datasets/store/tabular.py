"""Delimited text as importers read it, as instruments write it: blank and comment lines skipped,
CR / CRLF line ends, an optional trailing character stripped from every line, whitespace as a
delimiter; columns chosen by name or 0-based index, numbers checked, every error naming the file,
the recording, the column and the file's own line number (a short row: "line N has K fields,
expected M")."""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from datasets.store.errors import DataValidationError

TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
WHITESPACE = ("whitespace", r"\s+", " ")  # delimiters meaning "runs of spaces / tabs"


@dataclass(frozen=True)
class TextFormat:
    """How a lab's text files are laid out (an importer's ``text`` settings).

    ``delimiter``: one character, or 'whitespace' (runs of blanks / tabs); ``comment``: lines
    starting with it (after leading blanks) are skipped, None keeps every line; ``strip_trailing``:
    characters removed from the end of every line (e.g. a trailing backslash); ``header``: the first
    kept line names the columns."""

    delimiter: str = ","
    header: bool = True
    comment: str | None = "#"
    strip_trailing: str = ""

    @classmethod
    def from_config(cls, cfg: Any, **defaults: Any) -> "TextFormat":
        """From a config node / dict with any of the four keys (missing ones from ``defaults``, then the class)."""
        get = cfg.get if cfg is not None else (lambda k, d=None: d)
        kw = {k: get(k, defaults.get(k, getattr(cls, k))) for k in ("delimiter", "header", "comment", "strip_trailing")}
        kw["strip_trailing"] = kw["strip_trailing"] or ""
        return cls(**kw)


def read_text_rows(path: Path, rec_id: str, fmt: TextFormat) -> tuple[list[list[str]], list[int]]:
    """The kept rows of a text file split into fields, and each row's 1-based line number in the file."""
    try:
        raw = path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DataValidationError(str(path), f"not UTF-8 text: {exc}", rec_id) from exc
    except OSError as exc:
        raise DataValidationError(str(path), f"cannot read file: {exc}", rec_id) from exc
    rows, numbers = [], []
    splitter = re.compile(r"[ \t]+") if fmt.delimiter in WHITESPACE else None
    for n, line in enumerate(raw.replace("\r\n", "\n").replace("\r", "\n").split("\n"), start=1):
        if fmt.strip_trailing:
            line = line.rstrip().rstrip(fmt.strip_trailing)
        text = line.strip()
        if not text or (fmt.comment and text.startswith(fmt.comment)):
            continue
        if splitter is not None:
            fields = splitter.split(text)
        else:
            try:
                fields = next(csv.reader([line], delimiter=fmt.delimiter, skipinitialspace=True))
            except csv.Error as exc:
                raise DataValidationError(str(path), f"line {n}: cannot parse delimited text: {exc}", rec_id) from exc
        rows.append([f.strip() for f in fields])
        numbers.append(n)
    return rows, numbers


class DelimitedTable:
    """One text file. ``header``: the first kept line holds column names; otherwise columns are
    indices. ``fmt`` (a ``TextFormat``) overrides ``delimiter`` / ``header`` when given."""

    def __init__(self, path: str | Path, rec_id: str, delimiter: str = ",", header: bool = True, fmt: TextFormat | None = None) -> None:
        fmt = fmt or TextFormat(delimiter=delimiter, header=header)
        self.path, self.rec_id, self.header, self.format = Path(path), rec_id, fmt.header, fmt
        rows, numbers = read_text_rows(self.path, rec_id, fmt)
        if fmt.header:
            if not rows:
                raise DataValidationError(str(self.path), "file is empty: no header line", rec_id)
            names, header_line, rows, numbers = rows[0], numbers[0], rows[1:], numbers[1:]
        else:
            names = list(range(max((len(r) for r in rows), default=0)))
        if len(rows) == 0:
            raise DataValidationError(str(self.path), "file has no data rows", rec_id)
        for row, n in zip(rows, numbers, strict=True):
            if len(row) != len(names):
                raise DataValidationError(
                    str(self.path), f"line {n} has {len(row)} fields, expected {len(names)}"
                    + (" (the header's columns)" if fmt.header else " (the widest row)")
                    + (f"; delimiter {fmt.delimiter!r}" if len(row) == 1 else ""), rec_id)
        if fmt.header and len(set(names)) != len(names):
            dup = sorted({c for c in names if names.count(c) > 1})
            raise DataValidationError(str(self.path), f"line {header_line}: duplicate column names {dup}", rec_id)
        self.table = pd.DataFrame(rows, columns=names, dtype=str)
        self.numbers = np.asarray(numbers)

    def __len__(self) -> int:
        return len(self.table)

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
            raise KeyError(ref)
        key = ref if self.header else int(ref)
        if key not in self.table.columns:
            raise KeyError(ref)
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
        (numbers) or a strftime pattern such as '%H:%M:%S.%f'."""
        name, col = self.column(ref, "time")
        if time_format in TIME_SCALE:
            t = self.numeric(ref, "time") * TIME_SCALE[time_format]
        else:
            parsed = pd.to_datetime(col, format=time_format, errors="coerce")
            if parsed.isna().any():
                i = int(np.argmax(parsed.isna().to_numpy()))
                raise DataValidationError(str(self.path), f"line {self.line(i)}: time {col.iloc[i]!r} does not match format {time_format!r}", self.rec_id, name)
            t = (parsed - parsed.iloc[0]).dt.total_seconds().to_numpy()
        steps = np.diff(t)
        if (steps <= 0).any():
            i = int(np.argmax(steps <= 0)) + 1
            raise DataValidationError(str(self.path), f"line {self.line(i)}: timestamps not strictly increasing", self.rec_id, name)
        return t - t[0]

    def line(self, row: int) -> int:
        """File line number (1-based, counting skipped lines) of data row ``row``."""
        return int(self.numbers[row])
