"""Validating, lazily opened reader of a recording store.

The HDF5 handle is opened on first access in the process that uses it (a DataLoader worker opens
its own after the fork) and is dropped when the reader is pickled.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import h5py
import numpy as np
import pandas as pd

from core.errors import DataValidationError
from datasets.plugins import load_schema
from datasets.store.frames import VideoRefReader, frame_shape, read_frames
from datasets.store.schema import SCHEMA_VERSION, FamilySchema, get_schema
from datasets.store.validation import validate_recording


class RecordingStore:
    """Read access to one store file.

    ``manifest``: DataFrame, one row per recording. ``read(rec, channel, sl)``: samples of one
    channel, ``sl`` a slice or index over the time axis. Validation runs on construction.
    """

    def __init__(self, path: str | Path, validate: bool = True) -> None:
        self.path = Path(path)
        self._h5: h5py.File | None = None
        self._pid: int | None = None
        self._videos: VideoRefReader | None = None   # decodes video_ref frames (open captures, a small frame cache)
        self._videos_pid: int | None = None
        if not self.path.exists():
            raise DataValidationError(str(self.path), "store file does not exist (run the simulate or import stage first)")
        try:
            with h5py.File(self.path, "r") as h5:
                family = _attr(h5, "family", self.path)
                version = int(_attr(h5, "schema_version", self.path))
                if "manifest" not in h5:
                    raise DataValidationError(str(self.path), "no manifest dataset", field="manifest")
                rows = json.loads(h5["manifest"][()])
                groups = set(h5["recordings"].keys()) if "recordings" in h5 else set()
        except OSError as exc:
            raise DataValidationError(str(self.path), f"not a readable HDF5 file (truncated or another format): {exc}") from exc
        try:
            load_schema(family)
            self.schema: FamilySchema = get_schema(family)
        except KeyError as exc:
            raise DataValidationError(str(self.path), str(exc.args[0]), field="family") from exc
        if version != self.schema.version or version != SCHEMA_VERSION:
            raise DataValidationError(
                str(self.path), f"unknown schema version {version} (this code reads {self.schema.version})", field="schema_version"
            )
        self.family = family
        self.manifest = pd.DataFrame(rows)
        ids = list(self.manifest["recording_id"]) if len(self.manifest) else []
        for rid in ids:
            if rid not in groups:
                raise DataValidationError(str(self.path), "listed in the manifest but has no data group", rid, "recording_id")
        for rid in sorted(groups - set(ids)):
            raise DataValidationError(str(self.path), "data group not listed in the manifest", rid, "recording_id")
        if validate:
            self.validate()

    def validate(self) -> None:
        """Check every recording against the schema (see ``validate_recording``)."""
        h5 = self.h5
        for rid in self.manifest["recording_id"]:
            grp = h5["recordings"][rid]
            arrays = {}
            for name in grp.keys():
                ds = grp[name]
                spec = self.schema.channel(name) if name in self.schema.names else None
                if spec is not None and spec.frame:
                    # Frames are checked for shape and dtype without reading the pixels.
                    arrays[name] = _ShapeOnly(ds)
                else:
                    arrays[name] = ds[()]
            validate_recording(str(self.path), rid, arrays, self.schema)  # type: ignore[arg-type]

    @property
    def h5(self) -> h5py.File:
        if self._h5 is None or self._pid != os.getpid():
            self._h5 = h5py.File(self.path, "r")
            self._pid = os.getpid()
        return self._h5

    @property
    def recording_ids(self) -> list[str]:
        return list(self.manifest["recording_id"])

    def read(self, rec_id: str, channel: str, sl: slice | int | None = None) -> np.ndarray:
        """Samples ``sl`` of a channel (all when None); frames decoded whatever the store's encoding."""
        ds = self.h5["recordings"][rec_id][channel]
        if self._videos is None or self._videos_pid != os.getpid():   # captures are not shared with a forked worker
            self._videos, self._videos_pid = VideoRefReader(), os.getpid()
        return read_frames(ds, sl, self._videos)

    def shape(self, rec_id: str, channel: str) -> tuple[int, ...]:
        """(T, *sample shape) of a channel without reading it (an encoded frame channel too)."""
        return frame_shape(self.h5["recordings"][rec_id][channel])

    @property
    def frame_encoding(self) -> str:
        """How the store keeps its frames: raw, png, or jpeg<quality> (stores before the option: raw)."""
        value = self.h5.attrs.get("frame_encoding", "raw")
        return value.decode() if isinstance(value, bytes) else str(value)

    def has_channel(self, rec_id: str, channel: str) -> bool:
        return channel in self.h5["recordings"][rec_id]

    def attrs(self, rec_id: str, channel: str) -> dict:
        return dict(self.h5["recordings"][rec_id][channel].attrs)

    def close(self) -> None:
        if self._h5 is not None:
            self._h5.close()
        self._h5 = None
        if self._videos is not None:
            self._videos.close()
        self._videos = None

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_h5"] = None
        state["_pid"] = None
        state["_videos"] = state["_videos_pid"] = None   # captures do not pickle; a DataLoader worker opens its own
        return state


class _ShapeOnly:
    """Stands in for a frame dataset during validation: shape and dtype, no pixels read."""

    def __init__(self, ds: h5py.Dataset) -> None:
        self.shape = frame_shape(ds)
        self.dtype = np.dtype(ds.attrs["frame_dtype"]) if "frame_dtype" in ds.attrs else ds.dtype
        self.ndim = len(self.shape)


def _attr(h5: h5py.File, name: str, path: Path):
    if name not in h5.attrs:
        raise DataValidationError(str(path), f"missing file attribute '{name}'", field=name)
    value = h5.attrs[name]
    return value.decode() if isinstance(value, bytes) else value


def open_store(path: str | Path, validate: bool = True) -> RecordingStore:
    return RecordingStore(path, validate=validate)
