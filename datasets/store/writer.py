"""Atomic writer of a recording store: one HDF5 file plus a CSV copy of its manifest.

Layout of the HDF5 file::

    /                      attrs: family, schema_version, frame_encoding
    /manifest              JSON (one object per recording), the source of truth
    /recordings/<id>/<ch>  one dataset per channel, shape (T, *spec.shape), attrs unit, rate_hz;
                           a frame channel raw or one encoded image per sample (``frames``)

Everything is written to a temporary file beside the target and renamed at the end, so a crash
never leaves a half-written store behind.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd

from core.errors import DataValidationError
from core.files import atomic_write_text
from datasets.store.frames import FrameEncoding, write_frames
from datasets.store.schema import FamilySchema
from datasets.store.validation import validate_recording


def manifest_csv_path(store_path: str | Path) -> Path:
    """``data/<family>_<size>.h5`` -> ``data/<family>_<size>.manifest.csv``."""
    p = Path(store_path)
    return p.with_suffix(".manifest.csv")


class StoreWriter:
    """Collects recordings and commits them atomically on ``close()`` (or leaving a ``with``).

    >>> with StoreWriter("data/x.h5", schema) as w:
    ...     w.add("rec-0", {"time": t, "force": f}, {"user": "U0"}, rates={"force": 200.0})
    """

    def __init__(self, path: str | Path, schema: FamilySchema, frame_encoding: FrameEncoding | str | None = None) -> None:
        self.path = Path(path)
        self.schema = schema
        self.frame_encoding = frame_encoding if isinstance(frame_encoding, FrameEncoding) else FrameEncoding.from_config(frame_encoding)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = self.path.with_name(f".{self.path.name}.tmp-{os.getpid()}")
        self._h5 = h5py.File(self._tmp, "w")
        self._h5.attrs["family"] = schema.family
        self._h5.attrs["schema_version"] = schema.version
        self._h5.attrs["frame_encoding"] = self.frame_encoding.label
        self._rows: list[dict[str, Any]] = []
        self._closed = False

    def add(
        self,
        rec_id: str,
        channels: dict[str, np.ndarray],
        meta: dict[str, Any],
        rates: dict[str, float] | None = None,
    ) -> None:
        """Validate one recording against the schema and append it."""
        if any(r["recording_id"] == rec_id for r in self._rows):
            raise DataValidationError(str(self.path), "duplicate recording id", rec_id, "recording_id")
        missing = [c for c in self.schema.manifest_columns if c not in meta]
        if missing:
            raise DataValidationError(str(self.path), f"manifest columns missing: {missing}", rec_id, missing[0])
        arrays = {k: np.asarray(v) for k, v in channels.items()}
        n = validate_recording(str(self.path), rec_id, arrays, self.schema)
        grp = self._h5.create_group(f"recordings/{rec_id}")
        for spec in self.schema.channels:
            if spec.name not in arrays:
                continue
            arr = arrays[spec.name].astype(spec.dtype, copy=False)
            if spec.frame:  # one frame per chunk (raw) or per encoded image: random access by (recording, index)
                ds = write_frames(grp, spec.name, arr, self.frame_encoding)
            else:
                ds = grp.create_dataset(spec.name, data=arr)
            ds.attrs["unit"] = spec.unit
            if rates and spec.name in rates:
                ds.attrs["rate_hz"] = float(rates[spec.name])
        row = {"recording_id": rec_id, "family": self.schema.family, "n_samples": int(n)}
        row.update({k: _plain(v) for k, v in meta.items()})
        grp.attrs["meta"] = json.dumps(row)
        self._rows.append(row)

    def close(self) -> Path:
        """Write the manifest, close, rename into place; return the store path."""
        if self._closed:
            return self.path
        if not self._rows:
            self.abort()
            raise DataValidationError(str(self.path), "no recordings were added")
        self._h5.create_dataset("manifest", data=json.dumps(self._rows))
        self._h5.close()
        os.replace(self._tmp, self.path)
        frame = pd.DataFrame(self._rows)
        atomic_write_text(manifest_csv_path(self.path), frame.to_csv(index=False))
        self._closed = True
        return self.path

    def abort(self) -> None:
        """Drop everything written so far; the target path is left untouched."""
        if not self._closed:
            try:
                self._h5.close()
            finally:
                self._tmp.unlink(missing_ok=True)
                self._closed = True

    def __enter__(self) -> "StoreWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def _plain(v: Any) -> Any:
    if isinstance(v, np.generic):
        return v.item()
    return v
