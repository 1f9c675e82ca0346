"""Delimited text as importers read it: columns chosen by name or 0-based index, numbers checked,
every error naming the file, the recording, the column and the line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from datasets.store.errors import DataValidationError

TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6}


class DelimitedTable:
    """One text file. ``header``: the first line holds column names; otherwise columns are indices."""

    def __init__(self, path: str | Path, rec_id: str, delimiter: str = ",", header: bool = True) -> None:
        self.path, self.rec_id, self.header = Path(path), rec_id, header
        try:
            self.table = pd.read_csv(
                self.path, sep=delimiter, header=0 if header else None, dtype=str, engine="python", skipinitialspace=True,
                keep_default_na=False, na_filter=False,
            )
        except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as exc:
            raise DataValidationError(str(self.path), f"cannot parse delimited text: {exc}", rec_id) from exc
        except OSError as exc:
            raise DataValidationError(str(self.path), f"cannot read file: {exc}", rec_id) from exc
        self.first_line = 2 if header else 1
        if len(self.table) == 0:
            raise DataValidationError(str(self.path), "file has no data rows", rec_id)

    def __len__(self) -> int:
        return len(self.table)

    def has(self, ref: Any) -> bool:
        try:
            self._key(ref)
        except KeyError:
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
        except (KeyError, ValueError):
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
            raise DataValidationError(str(self.path), f"line {i + self.first_line}: value {col.iloc[i]!r} is not a finite number", self.rec_id, name)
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
        """File line number of data row ``row``."""
        return row + self.first_line
