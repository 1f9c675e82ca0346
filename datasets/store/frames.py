"""How a store keeps its frame channels: raw uint8 (one frame per HDF5 chunk), or one encoded
image per sample (PNG, lossless; JPEG with a quality) in a variable-length byte dataset. The choice
is per store (the file attribute ``frame_encoding``) and per channel (dataset attributes
``encoding``, ``frame_shape``); the reader decodes transparently, so a datamodule sees (T, H, W[, C])
uint8 whatever the encoding.

Measured (issue "Real recordings"): noisy 64 px frames do not shrink under HDF5's lzf / gzip filters
(ratio 1.0-1.1); per-frame JPEG at quality 95 saves about 4.6x at about 3 grey levels of error.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import h5py
import numpy as np

from datasets.store.errors import DataValidationError
from datasets.store.files import select_files

ENCODINGS = ("raw", "png", "jpeg")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")  # frames of a folder an importer reads


@dataclass(frozen=True)
class FrameEncoding:
    """``kind``: raw | png | jpeg; ``quality``: JPEG quality 1-100 (ignored otherwise)."""

    kind: str = "raw"
    quality: int = 95

    def __post_init__(self) -> None:
        if self.kind not in ENCODINGS:
            raise ValueError(f"frame encoding '{self.kind}' is not one of {ENCODINGS}")
        if not 1 <= int(self.quality) <= 100:
            raise ValueError(f"JPEG quality must be in 1..100, got {self.quality}")

    @classmethod
    def from_config(cls, cfg) -> "FrameEncoding":
        """From a string ('jpeg') or a node {kind, quality}; None -> raw."""
        if cfg is None:
            return cls()
        if isinstance(cfg, str):
            return cls(cfg)
        return cls(str(cfg.get("kind", "raw")), int(cfg.get("quality", 95)))

    @property
    def label(self) -> str:
        return f"jpeg{self.quality}" if self.kind == "jpeg" else self.kind

    def encode(self, frame: np.ndarray) -> np.ndarray:
        """One (H, W[, C]) uint8 frame -> its encoded bytes as a uint8 vector."""
        params = [cv2.IMWRITE_JPEG_QUALITY, int(self.quality)] if self.kind == "jpeg" else [cv2.IMWRITE_PNG_COMPRESSION, 3]
        ok, buf = cv2.imencode(".jpg" if self.kind == "jpeg" else ".png", np.ascontiguousarray(frame), params)
        if not ok:
            raise ValueError(f"cannot encode a frame of shape {frame.shape} as {self.kind}")
        return buf.reshape(-1)


def write_frames(grp: h5py.Group, name: str, frames: np.ndarray, encoding: FrameEncoding) -> h5py.Dataset:
    """Write a (T, H, W[, C]) uint8 channel into ``grp`` with ``encoding``."""
    frames = np.asarray(frames)
    if encoding.kind == "raw":
        ds = grp.create_dataset(name, data=frames, chunks=(1, *frames.shape[1:]) if len(frames) else None)
    else:
        ds = grp.create_dataset(name, shape=(len(frames),), dtype=h5py.vlen_dtype(np.uint8))
        for i, f in enumerate(frames):
            ds[i] = encoding.encode(f)
        ds.attrs["frame_shape"] = np.asarray(frames.shape[1:], dtype=np.int64)
        ds.attrs["frame_dtype"] = str(frames.dtype)
        if encoding.kind == "jpeg":
            ds.attrs["quality"] = int(encoding.quality)
    ds.attrs["encoding"] = encoding.kind
    return ds


def is_encoded(ds: h5py.Dataset) -> bool:
    enc = ds.attrs.get("encoding", "raw")
    return (enc.decode() if isinstance(enc, bytes) else str(enc)) != "raw"


def frame_shape(ds: h5py.Dataset) -> tuple[int, ...]:
    """(T, H, W[, C]) of a frame channel, raw or encoded, without decoding anything."""
    if is_encoded(ds):
        return (ds.shape[0], *(int(v) for v in ds.attrs["frame_shape"]))
    return tuple(ds.shape)


def read_frames(ds: h5py.Dataset, sl=None) -> np.ndarray:
    """Frames ``sl`` (None: all; an int: one frame; a slice or increasing indices) decoded to uint8."""
    if not is_encoded(ds):
        return ds[()] if sl is None else ds[sl]
    shape = tuple(int(v) for v in ds.attrs["frame_shape"])
    flag = cv2.IMREAD_UNCHANGED

    def decode(buf: np.ndarray) -> np.ndarray:
        img = cv2.imdecode(np.asarray(buf, dtype=np.uint8), flag)
        if img is None or img.shape != shape:
            raise ValueError(f"{ds.name}: a stored frame does not decode to {shape}")
        return img

    if isinstance(sl, (int, np.integer)):
        return decode(ds[int(sl)])
    bufs = ds[()] if sl is None else ds[sl]
    if len(bufs) == 0:
        return np.zeros((0, *shape), dtype=np.uint8)
    return np.stack([decode(b) for b in bufs])


def decode_source_frames(path: Path, rec_id: str, fit: Callable[[np.ndarray], np.ndarray],
                         exclude: Sequence[str] | None = None) -> list[np.ndarray]:
    """The frames of a lab's video: a video file (decoded by OpenCV) or a folder of images (sorted by
    name, ``exclude`` globs left out), each BGR frame passed through ``fit`` (resize, colour order).
    Every failure is a ``DataValidationError`` naming the file and recording (field 'video')."""
    frames: list[np.ndarray] = []
    if path.is_dir():
        try:
            files = [f for f in select_files([str(path / "*")], exclude) if f.suffix.lower() in IMAGE_SUFFIXES]
        except FileNotFoundError:
            files = []
        if not files:
            raise DataValidationError(str(path), f"folder has no image files ({', '.join(IMAGE_SUFFIXES)})", rec_id, "video")
        for f in files:
            img = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if img is None:
                raise DataValidationError(str(f), "unreadable image", rec_id, "video")
            frames.append(fit(img))
        return frames
    if not path.exists():
        raise DataValidationError(str(path), "video file does not exist", rec_id, "video")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise DataValidationError(str(path), "OpenCV cannot open this video", rec_id, "video")
        ok, img = cap.read()
        while ok:
            frames.append(fit(img))
            ok, img = cap.read()
    finally:
        cap.release()
    if not frames:
        raise DataValidationError(str(path), "no frame could be decoded (unreadable or empty video)", rec_id, "video")
    return frames
