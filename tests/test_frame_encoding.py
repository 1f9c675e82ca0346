"""Frames in a store, raw or encoded per store (PNG lossless, JPEG with a quality), read back
transparently by the reader with the shapes and dtypes the schema promises."""

from __future__ import annotations

import cv2
import h5py
import numpy as np
import pytest

from datasets.store.errors import DataValidationError
from datasets.store.frames import FrameEncoding
from datasets.store.reader import open_store
from datasets.store.schema import ChannelSpec, FamilySchema, register_schema
from datasets.store.writer import StoreWriter

SCHEMA = register_schema(FamilySchema(
    "frametest", (ChannelSpec("time", (), unit="s"), ChannelSpec("frames", (0, 0, 3), kind="u", frame=True, dtype="uint8")), ("subject",)))


def scene(n: int = 6, h: int = 24, w: int = 32, seed: int = 0) -> np.ndarray:
    """Smooth colour frames (a moving disc on a gradient) plus sensor noise, (n, h, w, 3) uint8."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:h, :w]
    out = []
    for i in range(n):
        base = np.stack([xx * 4, yy * 6, np.full_like(xx, 90)], -1).astype(float)
        base[(yy - h / 2) ** 2 + (xx - 4 - 3 * i) ** 2 < 30] = (230, 40, 40)
        out.append(np.clip(base + rng.normal(0, 2, base.shape), 0, 255).astype(np.uint8))
    return np.stack(out)


def write(path, frames, encoding):
    with StoreWriter(path, SCHEMA, frame_encoding=encoding) as w:
        w.add("r0", {"time": np.arange(len(frames), dtype=np.float32) / 30, "frames": frames}, {"subject": "s0"})
    return open_store(path)


@pytest.mark.parametrize("encoding", ["raw", "png", FrameEncoding("jpeg", 90)])
def test_frames_round_trip_through_every_encoding(tmp_path, encoding):
    frames = scene()
    store = write(tmp_path / "s.h5", frames, encoding)
    kind = encoding if isinstance(encoding, str) else encoding.kind
    assert store.frame_encoding == (kind if kind != "jpeg" else "jpeg90")
    assert store.shape("r0", "frames") == frames.shape
    every, one, part = store.read("r0", "frames"), store.read("r0", "frames", 2), store.read("r0", "frames", slice(1, 4))
    assert every.dtype == np.uint8 and every.shape == frames.shape and one.shape == frames.shape[1:] and part.shape == (3, *frames.shape[1:])
    np.testing.assert_array_equal(part, every[1:4])
    np.testing.assert_array_equal(one, every[2])
    if kind in ("raw", "png"):
        np.testing.assert_array_equal(every, frames)  # lossless
    else:
        # the same error as OpenCV's own JPEG round trip of each frame (an independent encode / decode)
        ref = np.stack([cv2.imdecode(cv2.imencode(".jpg", f, [cv2.IMWRITE_JPEG_QUALITY, 90])[1], cv2.IMREAD_UNCHANGED) for f in frames])
        np.testing.assert_array_equal(every, ref)
        assert 0 < np.abs(every.astype(int) - frames).mean() < 8  # lossy, but close (chroma subsampling on tiny frames)


def test_encoded_frames_are_validated_without_decoding(tmp_path):
    store = write(tmp_path / "s.h5", scene(), "png")
    store.close()
    with h5py.File(store.path, "r+") as h5:  # a frame shape the schema refuses (2 colour channels)
        h5["recordings/r0/frames"].attrs["frame_shape"] = np.array([24, 32, 2])
    with pytest.raises(DataValidationError, match="field 'frames'.*shape"):
        open_store(store.path)


def test_jpeg_is_smaller_than_raw_on_smooth_frames(tmp_path):
    frames = scene(n=20, h=120, w=160)
    raw = write(tmp_path / "raw.h5", frames, "raw").path.stat().st_size
    jpg = write(tmp_path / "jpg.h5", frames, FrameEncoding("jpeg", 95)).path.stat().st_size
    assert jpg < raw / 2


def test_unknown_encoding_is_refused():
    with pytest.raises(ValueError, match="not one of"):
        FrameEncoding("webm")
    with pytest.raises(ValueError, match="quality"):
        FrameEncoding("jpeg", 0)
