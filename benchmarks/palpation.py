"""Palpation benchmarks (part of `make bench`), ratios measured in the same run:

1. Frames per second through the data path (store -> decoded, resized, normalised tensor batch)
   against a naive loop that opens the file for every frame.
2. The feature cache: setting up a fold's data the second time (features read from the cache)
   against the first time (frames resampled and encoded by the backbone).
3. The price of end-to-end fine-tuning (``model.finetune.enabled``): one training epoch with the
   backbone trained on the frames against one epoch on cached features.
"""

from __future__ import annotations

import time
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.nn import functional as F

from datasets.palpation.datamodule import InputSpec, PalpationDataModule, _cached_sequence
from datasets.palpation.generate import recording_plan, simulate_store
from datasets.palpation.sequences import SequenceSpec
from datasets.store import open_store


def bench_frames(store_path: Path, n_frames: int, size: int = 64) -> dict[str, float]:
    store = open_store(store_path)
    rid = store.recording_ids[0]
    total = len(store.read(rid, "frame_time"))
    idx = np.arange(min(n_frames, total))
    t0 = time.perf_counter()
    for i in range(0, len(idx), 64):  # the data path: one slice read per batch from the open handle
        x = torch.from_numpy(store.read(rid, "frames", slice(int(idx[i]), int(idx[min(i + 63, len(idx) - 1)]) + 1))).permute(0, 3, 1, 2)
        F.interpolate(x.float() / 255.0, size=(size, size), mode="bilinear", align_corners=False)
    fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    for i in idx:  # naive: open, read one frame, close, resize it alone
        with h5py.File(store_path, "r") as h5:
            f = h5["recordings"][rid]["frames"][int(i)]
        F.interpolate(torch.from_numpy(f).permute(2, 0, 1)[None].float() / 255.0, size=(size, size), mode="bilinear", align_corners=False)
    naive = time.perf_counter() - t0
    return {"fast_fps": len(idx) / fast, "naive_fps": len(idx) / naive, "ratio": naive / fast}


def bench_feature_cache(store_path: Path, tmp: Path, backbone: str = "resnet18") -> dict[str, float]:
    store = open_store(store_path)
    ids = store.recording_ids

    def setup() -> float:
        _cached_sequence.cache_clear()
        dm = PalpationDataModule(store, ids[2:], [], ids[:2], SequenceSpec(), InputSpec(), backbone, "none", 32, str(tmp / "cache"), progress=False)
        t0 = time.perf_counter()
        dm.setup()
        return time.perf_counter() - t0

    cold, warm = setup(), setup()
    return {"cold_s": cold, "warm_s": warm, "ratio": cold / warm}


def bench_finetune_epoch(store_path: Path, tmp: Path, backbone: str = "resnet18") -> dict[str, float]:
    from models.palpation.module import PalpationModule

    store = open_store(store_path)
    ids = store.recording_ids

    def epoch(finetune: bool) -> float:
        dm = PalpationDataModule(store, ids[2:], [], ids[:2], SequenceSpec(), InputSpec(), backbone, "none", 32, str(tmp / "cache"),
                                 progress=False, finetune=finetune)
        dm.setup()
        ft = {"backbone": backbone, "input_size": 32, "lr": 1e-4, "chunk": 64, "checkpointing": True} if finetune else None
        module = PalpationModule(dm.video_dim, 18, True, "bilstm", 64, 32, 1, 0.1, 3e-3, 1e-4, finetune=ft).train()
        module.set_normalizer(dm.stats)
        opt = module.configure_optimizers()
        t0 = time.perf_counter()
        for batch in dm.train_dataloader():
            loss = module._loss(module(batch), batch)
            opt.zero_grad()
            loss.backward()
            opt.step()
        return time.perf_counter() - t0

    frozen, tuned = epoch(False), epoch(True)
    return {"frozen_s": frozen, "finetune_s": tuned, "ratio": tuned / frozen}


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    per_cell, duration, n_frames = (1, 3.0, 60) if quick else (2, 12.0, 300)
    store_path = simulate_store(tmp / "palpation_bench.h5", recording_plan(["O1", "O2"], per_cell), duration, 32, seed=4, progress=False)
    rows = []
    r = bench_frames(store_path, n_frames)
    rows.append(("frames/s data path / naive per-frame open", r["ratio"], ">= 1 (higher is better)",
                 f"{r['fast_fps']:.0f} vs {r['naive_fps']:.0f} frames/s (store -> resized tensor)"))
    r = bench_feature_cache(store_path, tmp)
    rows.append(("fold setup without / with the feature cache", r["ratio"], ">= 1 (higher is better)",
                 f"{r['cold_s']:.2f} s first run vs {r['warm_s']:.2f} s second run (resnet18, {len(open_store(store_path).recording_ids)} recordings)"))
    r = bench_finetune_epoch(store_path, tmp)
    rows.append(("training epoch fine-tuned / frozen backbone", r["ratio"], "the cost of model.finetune (lower is cheaper)",
                 f"{r['finetune_s']:.2f} s vs {r['frozen_s']:.2f} s per epoch (resnet18 at 32 x 32, checkpointed chunks of 64 frames)"))
    return rows
