"""Frames of a fold read from the store when a batch asks for them (the store keeps them encoded,
one chunk per frame), decoded ones kept in a least-recently-used cache of bounded size: a fold at
paper size (about 42 GB decoded) never sits in memory, while a default-size fold (well under the
budget) is decoded once, as before."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from core.errors import ConfigError
from datasets.store.reader import RecordingStore


class FrameCache:
    """``get(rids, steps)`` -> (B, H, W, 3) uint8, frame ``steps[i]`` of recording ``rids[i]`` in
    the order asked. Frames missing from the cache are read per recording in one increasing-index
    read; the cache holds at most ``budget_mb`` MiB of decoded frames (0: none)."""

    def __init__(self, store: RecordingStore, budget_mb: float = 1024.0) -> None:
        if budget_mb < 0:
            raise ConfigError(f"frame cache budget must be >= 0 MiB, got {budget_mb}")
        self.store, self.budget = store, int(budget_mb * 2**20)
        self._frames: OrderedDict[tuple[str, int], np.ndarray] = OrderedDict()
        self.nbytes = 0
        self.decoded = 0   # frames decoded so far (what the cache saves shows here)

    def get(self, rids: list[str] | np.ndarray, steps: list[int] | np.ndarray) -> np.ndarray:
        keys = [(str(r), int(s)) for r, s in zip(rids, steps, strict=True)]
        found: dict[tuple[str, int], np.ndarray] = {}
        missing: dict[str, set[int]] = {}
        for k in keys:
            if k in self._frames:
                self._frames.move_to_end(k)
                found[k] = self._frames[k]
            else:
                missing.setdefault(k[0], set()).add(k[1])
        for rid, wanted in missing.items():
            idx = sorted(wanted)
            frames = self.store.read(rid, "frames", idx)
            self.decoded += len(idx)
            for s, f in zip(idx, frames, strict=True):
                found[(rid, s)] = f
                self._put((rid, s), f)
        if not keys:
            return np.zeros((0, 0, 0, 3), dtype=np.uint8)
        return np.stack([found[k] for k in keys])

    def _put(self, key: tuple[str, int], frame: np.ndarray) -> None:
        if frame.nbytes > self.budget:
            return
        self._frames[key] = frame
        self.nbytes += frame.nbytes
        while self.nbytes > self.budget:
            _, old = self._frames.popitem(last=False)
            self.nbytes -= old.nbytes
