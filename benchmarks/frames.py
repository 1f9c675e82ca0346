"""Frame encodings of a store (part of `make bench`), each against raw uint8 in the same run:

1. store size raw / encoded (how many times smaller) for PNG and JPEG at qualities 95 and 80, and for
   ``video_ref`` (the store keeps a reference to the source video: raw store / (store + video file),
   the video an MJPG .avi at OpenCV's default quality, what a lab's camera might hand over);
2. frames read per second encoded / raw (random access one frame at a time, as a DataLoader reads;
   for video_ref also in order, where decoding needs no seek);
the detail gives the mean absolute error in grey levels (video_ref: against the frames before the
video was encoded; the store reproduces the video exactly).

Frames: an endoscope-like textured surface under moving light with sensor noise (sigma 2 grey levels).
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np

from datasets.store.frames import FrameEncoding, VideoSource
from datasets.store.reader import open_store
from datasets.store.schema import ChannelSpec, FamilySchema, register_schema
from datasets.store.writer import StoreWriter

SCHEMA = register_schema(FamilySchema(
    "framebench", (ChannelSpec("time", (), unit="s"), ChannelSpec("frames", (0, 0, 3), kind="u", frame=True, dtype="uint8")), ("subject",)))


def frames(n: int, size: int, seed: int = 0) -> np.ndarray:
    """(n, size, size, 3) uint8: smooth texture, a moving specular highlight, noise."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[:size, :size] / size
    texture = sum(np.sin(2 * np.pi * (f * xx + g * yy) + rng.uniform(0, 6)) / f for f, g in ((2, 1), (5, 3), (11, 7)))
    out = []
    for i in range(n):
        light = np.exp(-((xx - 0.3 - 0.4 * i / n) ** 2 + (yy - 0.5) ** 2) / 0.05)
        grey = 110 + 25 * texture + 90 * light
        rgb = np.stack([grey * 1.1, grey * 0.7, grey * 0.6], -1) + rng.normal(0, 2, (size, size, 3))
        out.append(np.clip(rgb, 0, 255).astype(np.uint8))
    return np.stack(out)


def write(path: Path, video: np.ndarray, encoding: FrameEncoding) -> Path:
    with StoreWriter(path, SCHEMA, frame_encoding=encoding) as w:
        w.add("r0", {"time": np.arange(len(video), dtype=np.float32), "frames": video}, {"subject": "s"})
    return path


def write_video(path: Path, video: np.ndarray, fps: float = 30.0) -> Path:
    """(n, H, W, 3) RGB frames as an MJPG .avi (OpenCV's encoder, offline)."""
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (video.shape[2], video.shape[1]))
    for f in video:
        writer.write(np.ascontiguousarray(f[..., ::-1]))
    writer.release()
    return path


def write_reference(path: Path, video_path: Path, n: int, frame_shape: tuple[int, ...]) -> Path:
    """A video_ref store of the video file (frames as recorded, no resize)."""
    enc = FrameEncoding("video_ref")
    enc.sources["r0"] = VideoSource.of(video_path)
    placeholder = np.broadcast_to(np.zeros(frame_shape, dtype=np.uint8), (n, *frame_shape))   # only its shape is stored
    with StoreWriter(path, SCHEMA, frame_encoding=enc) as w:
        w.add("r0", {"time": np.arange(n, dtype=np.float32), "frames": placeholder}, {"subject": "s"})
    return path


def read_rate(path: Path, n: int, rng: np.random.Generator, in_order: bool = False) -> tuple[float, np.ndarray]:
    store = open_store(path)
    order = np.arange(n) if in_order else rng.permutation(n)
    t0 = time.perf_counter()
    out = [store.read("r0", "frames", int(i)) for i in order]
    rate = n / (time.perf_counter() - t0)
    decoded = np.empty((n, *out[0].shape), dtype=np.uint8)
    decoded[order] = np.stack(out)
    store.close()
    return rate, decoded


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    n, size = (40, 64) if quick else (400, 224)
    video = frames(n, size)
    rng = np.random.default_rng(1)
    raw = write(tmp / "raw.h5", video, FrameEncoding("raw"))
    raw_rate, _ = read_rate(raw, n, rng)
    out = []
    for enc in (FrameEncoding("png"), FrameEncoding("jpeg", 95), FrameEncoding("jpeg", 80)):
        path = write(tmp / f"{enc.label}.h5", video, enc)
        rate, decoded = read_rate(path, n, rng)
        err = float(np.abs(decoded.astype(int) - video).mean())
        out.append((f"store size raw / {enc.label} ({n} frames {size} px)", raw.stat().st_size / path.stat().st_size,
                    "> 1 (smaller store)", f"{path.stat().st_size / 1e6:.2f} MB vs {raw.stat().st_size / 1e6:.2f} MB raw"))
        out.append((f"frames/s {enc.label} / raw", rate / raw_rate, "the decode cost (1 = free)",
                    f"{rate:.0f} vs {raw_rate:.0f} frames/s; mean abs error {err:.2f} grey levels"))
    avi = write_video(tmp / "source.avi", video)
    ref = write_reference(tmp / "video_ref.h5", avi, n, video.shape[1:])
    kept = ref.stat().st_size + avi.stat().st_size
    out.append((f"store size raw / (video_ref store + source video) ({n} frames {size} px)", raw.stat().st_size / kept,
                "> 1 (less disk)", f"store {ref.stat().st_size / 1e3:.1f} kB + video {avi.stat().st_size / 1e6:.2f} MB vs "
                                   f"{raw.stat().st_size / 1e6:.2f} MB raw"))
    for in_order in (False, True):
        rate, decoded = read_rate(ref, n, rng, in_order)
        err = float(np.abs(decoded.astype(int) - video).mean())
        out.append((f"frames/s video_ref / raw ({'in order' if in_order else 'random access'})", rate / raw_rate,
                    "the decode cost (1 = free)", f"{rate:.0f} vs {raw_rate:.0f} frames/s; mean abs error {err:.2f} grey levels "
                                                  "(the source video's own codec)"))
    return out
