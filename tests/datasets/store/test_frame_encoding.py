"""Frames in a store, raw or encoded per store (PNG lossless, JPEG with a quality), read back
transparently by the reader with the shapes and dtypes the schema promises."""

from __future__ import annotations

import cv2
import h5py
import numpy as np
import pytest

from core.errors import DataValidationError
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


# --- video_ref: frames as a reference to the source video, decoded on demand -------------------------

def write_avi(path, frames_rgb: np.ndarray, fps: float = 30.0):
    """An MJPG .avi of (T, H, W, 3) RGB frames (OpenCV's own encoder, offline)."""
    h, w = frames_rgb.shape[1:3]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    assert vw.isOpened()
    for f in frames_rgb:
        vw.write(np.ascontiguousarray(f[..., ::-1]))
    vw.release()
    return path


def decoded_rgb(path, hw=None) -> np.ndarray:
    """Every frame of a video decoded in order by OpenCV, fitted as an importer does (an independent read)."""
    cap, out = cv2.VideoCapture(str(path)), []
    ok, img = cap.read()
    while ok:
        if hw is not None:
            img = cv2.resize(img, (hw[1], hw[0]), interpolation=cv2.INTER_AREA)
        out.append(img[..., ::-1])
        ok, img = cap.read()
    cap.release()
    return np.stack(out)


def video_ref_store(tmp_path, n: int = 40, hw=None):
    from datasets.store.frames import VideoSource

    video = write_avi(tmp_path / "clip.avi", scene(n=n, h=48, w=64))
    ref = decoded_rgb(video, hw)
    enc = FrameEncoding("video_ref")
    enc.sources["r0"] = VideoSource.of(video, hw)
    return write(tmp_path / "ref.h5", ref, enc), video, ref


def test_video_ref_reads_the_source_frames_on_demand(tmp_path):
    store, video, ref = video_ref_store(tmp_path, hw=(24, 32))
    assert store.frame_encoding == "video_ref" and store.shape("r0", "frames") == (40, 24, 32, 3)
    with h5py.File(store.path) as h5:
        ds = h5["recordings/r0/frames"]
        assert ds.attrs["encoding"] == "video_ref" and ds.attrs["source_path"] == str(video.resolve())
        assert np.array_equal(ds[()], np.arange(40)) and ds.attrs["source_size"] == video.stat().st_size
    np.testing.assert_array_equal(store.read("r0", "frames"), ref)                     # all, in order
    for i in (37, 3, 4, 5, 20, 0, 39):                                                  # random access: seeks back and forth
        np.testing.assert_array_equal(store.read("r0", "frames", i), ref[i])
    np.testing.assert_array_equal(store.read("r0", "frames", slice(10, 14)), ref[10:14])
    videos = store._videos
    assert videos.hits > 0 and videos.decoded <= 40 + 2                                 # the cache answers repeats
    assert store.path.stat().st_size < ref.nbytes / 4                                   # no pixels in the store


def test_video_ref_refuses_a_changed_or_moved_source(tmp_path):
    store, video, _ = video_ref_store(tmp_path, n=10)
    store.close()
    other = scene(n=12, h=48, w=64, seed=3)
    write_avi(video, other)                                                             # re-recorded in place
    with pytest.raises(DataValidationError, match=r"changed since import") as err:
        open_store(store.path).read("r0", "frames", 0)
    assert err.value.recording == "r0" and err.value.field == "frames" and str(video.resolve()) in str(err.value)
    video.rename(tmp_path / "moved.avi")
    with pytest.raises(DataValidationError, match=r"gone \(moved or deleted"):
        open_store(store.path).read("r0", "frames")


def test_video_ref_needs_a_source(tmp_path):
    with pytest.raises(ValueError, match="video_ref needs the source video"):
        with StoreWriter(tmp_path / "never.h5", SCHEMA, frame_encoding=FrameEncoding("video_ref")) as w:
            w.add("r0", {"time": np.arange(3, dtype=np.float32), "frames": scene(3)}, {"subject": "s"})
    assert not (tmp_path / "never.h5").exists()
