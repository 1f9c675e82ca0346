"""Suture benchmarks (part of `make bench`), ratios measured in the same run:

1. Inference latency per frame of the full proposed network at the paper's input size (320 x 240,
   the light Inception-ResNet-v2 at width 1 and the temporal head over T = 32 steps, one new frame
   per step: the encoder runs once per frame and the head over the last 32 features) on this CPU,
   against comparison network 3 (the small CNN); the paper: 12.13 ms on a TITAN V.
2. Frames per second through the datamodule's video data path (per-batch store reads, no frame
   cache: JPEG batch -> [-1, 1] tensor) against a naive per-frame decode (open the store, read and
   decode one frame, close).
3. The same data path with the frame cache over several epochs, as the encoder trains: the first
   epoch decodes every frame, the later ones read the decoded frames from the cache (the epochs after
   the first against the naive decode; goal >= 5x).
"""

from __future__ import annotations

import time
from pathlib import Path

import h5py
import torch

from datasets.store.frames import read_frames
from datasets.store.reader import open_store
from datasets.suture.augment import preprocess
from datasets.suture.datamodule import POSITION_DIM, Rig, SutureDataModule  # POSITION_DIM: position and displacement since the grasp
from datasets.suture.generate import sequence_plan, simulate_store
from models.suture.inception_resnet import LightInceptionResNetV2
from models.suture.networks import SmallCNN, TemporalHead


def _per_call(fn, reps: int) -> float:
    fn()  # warm-up
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    return (time.perf_counter() - t0) / reps


def bench_latency(reps: int, hw: tuple[int, int] = (240, 320), threads: int = 1) -> dict[str, float]:
    """Milliseconds per frame on ``threads`` intra-op threads (1: stable on a shared 2-core machine,
    where 2 contended threads measured 25 x slower)."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        return _latency(reps, hw)
    finally:
        torch.set_num_threads(before)


def _latency(reps: int, hw: tuple[int, int]) -> dict[str, float]:
    torch.manual_seed(0)
    enc, head, cnn = LightInceptionResNetV2().eval(), TemporalHead(1536 + POSITION_DIM).eval(), SmallCNN().eval()
    frame = torch.zeros(1, 3, *hw)
    history = torch.zeros(1, 32, 1536 + POSITION_DIM)

    def full() -> None:
        with torch.inference_mode():
            f = enc.features(frame)
            history[0, :-1] = history[0, 1:].clone()
            history[0, -1, :1536] = f[0]
            head(history)

    def small() -> None:
        with torch.inference_mode():
            cnn(frame)

    return {"full_ms": 1e3 * _per_call(full, reps), "cnn_ms": 1e3 * _per_call(small, reps)}


def _one_recording(store_path: Path, batch: int, **dm_kw) -> tuple[SutureDataModule, str, tuple[int, int]]:
    """A set-up datamodule whose test split is the store's first recording, its id and frame size."""
    store = open_store(store_path)
    rid = store.recording_ids[0]
    hw = store.shape(rid, "frames")[1:3]
    dm = SutureDataModule(store, [], [], [rid], Rig(), hw, eval_batch_size=batch, **dm_kw)
    dm.setup()
    return dm, rid, hw


def _read_frames(dm: SutureDataModule, n_frames: int) -> int:
    """Frames read through the datamodule's test loader, stopping once ``n_frames`` are read."""
    n = 0
    for b in dm.predict_dataloader():
        n += len(b["y"])
        if n >= n_frames:
            break
    return n


def bench_video_path(store_path: Path, n_frames: int, batch: int = 32) -> dict[str, float]:
    """Frames per second of the datamodule's own data path (per-batch store reads through a
    ``FrameCache`` of budget 0: every frame decoded, nothing cached, as at paper size) against a
    naive per-frame decode (open the store, read and decode one frame, close)."""
    dm, rid, hw = _one_recording(store_path, batch, frame_cache_mb=0)
    t0 = time.perf_counter()
    n = _read_frames(dm, n_frames)
    fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in range(n):
        with h5py.File(store_path, "r") as h5:
            f = read_frames(h5["recordings"][rid]["frames"], i)
        preprocess(torch.from_numpy(f[None]), hw)
    naive = time.perf_counter() - t0
    return {"fast_fps": n / fast, "naive_fps": n / naive, "ratio": naive / fast}


def bench_cached_epochs(store_path: Path, n_frames: int, epochs: int = 3, batch: int = 32) -> dict[str, float]:
    """Frames per second of the first epoch and of the later ones through the datamodule's data path
    with its frame cache (default budget), over the first ``n_frames`` frames of one recording."""
    dm, _, _ = _one_recording(store_path, batch)
    times = []
    for _ in range(max(2, epochs)):
        t0 = time.perf_counter()
        n = _read_frames(dm, n_frames)
        times.append(time.perf_counter() - t0)
    later = sum(times[1:]) / len(times[1:])
    return {"first_fps": n / times[0], "cached_fps": n / later, "decoded": float(dm.frames.decoded)}


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    reps, hw = (2, (120, 160)) if quick else (10, (240, 320))
    r = bench_latency(reps, hw)
    out = [("per-frame latency proposed / comparison network 3", r["full_ms"] / r["cnn_ms"], "the price of the encoder (lower is cheaper)",
            f"{r['full_ms']:.1f} ms vs {r['cnn_ms']:.2f} ms per frame at {hw[1]} x {hw[0]} on CPU (1 thread; "
            f"the paper: 12.13 ms on a TITAN V)")]
    plan = sequence_plan(["Skin1"], [1], [60], [2.0], 1, [], [1.0], 0)
    frame_hw = (60, 80) if quick else (240, 320)
    store = simulate_store(tmp / "suture_bench.h5", plan, frame_hw, 10.0 if quick else 30.0, seed=3, progress=False)
    v = bench_video_path(store, 40 if quick else 200)
    out.append(("frames/s video data path / naive per-frame decode", v["ratio"], ">= 1 (higher is better)",
                f"{v['fast_fps']:.0f} vs {v['naive_fps']:.0f} frames/s (the datamodule's per-batch reads, no frame cache: JPEG store -> [-1, 1] tensor, "
                f"{frame_hw[1]} x {frame_hw[0]})"))
    c = bench_cached_epochs(store, 40 if quick else 200)
    out.append(("frames/s video data path, epochs after the first (frame cache) / naive per-frame decode", c["cached_fps"] / v["naive_fps"],
                ">= 5 (higher is better)",
                f"{c['cached_fps']:.0f} vs {v['naive_fps']:.0f} frames/s ({c['first_fps']:.0f} in the first epoch, which decodes; "
                f"{int(c['decoded'])} frames decoded in all; the encoder's training reads every frame many times)"))
    return out
