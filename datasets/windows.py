"""Fixed-length history windows over in-memory recordings, gathered without per-sample copies.

A window ending at sample t covers ``t - (history - 1) * stride ... t`` every ``stride`` samples.
All recordings of a split are concatenated once (per process); a batch is one fancy-index of that
array, so a window costs no per-recording copy.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from torch.utils.data import Dataset


@dataclass(frozen=True)
class WindowSpec:
    """History length (steps) and step stride (samples); ``span`` is the samples one window covers."""

    history: int
    stride: int = 1

    @property
    def span(self) -> int:
        return (self.history - 1) * self.stride + 1

    @property
    def offsets(self) -> np.ndarray:
        return np.arange(-(self.history - 1) * self.stride, 1, self.stride)


def window_ends(n_samples: int, spec: WindowSpec, horizon: int, step: int) -> np.ndarray:
    """End indices t with a full history and a full future (t + horizon < T), every ``step``."""
    first = spec.span - 1
    last = n_samples - 1 - horizon
    if last < first:
        return np.zeros(0, dtype=np.int64)
    return np.arange(first, last + 1, step, dtype=np.int64)


def identity_collate(batch):
    """The dataset returns whole batches (``__getitems__``); nothing to collate."""
    return batch


class WindowSet(Dataset):
    """Windows over recordings: item i = (features (L, C), target, recording index, end index).

    ``load(rec_id) -> (features (T, C) float32, targets (T,) float32, ends (N,) int64)`` is called
    once per recording; the recordings are concatenated into one array that batches index into.
    """

    def __init__(self, rec_ids: list[str], load: Callable[[str], tuple[np.ndarray, np.ndarray, np.ndarray]], spec: WindowSpec) -> None:
        self.rec_ids = list(rec_ids)
        self.spec = spec
        parts = [load(rid) for rid in self.rec_ids]
        self.lengths = np.array([len(p[0]) for p in parts], dtype=np.int64)
        self.base = np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)
        index = [np.stack([np.full(len(p[2]), i, dtype=np.int64), p[2]], axis=1) for i, p in enumerate(parts)]
        self.index = np.concatenate(index) if index else np.zeros((0, 2), dtype=np.int64)
        self.features = np.ascontiguousarray(np.concatenate([p[0] for p in parts]), dtype=np.float32)
        self.targets = np.concatenate([p[1] for p in parts]).astype(np.float32)

    def __len__(self) -> int:
        return len(self.index)

    def __getitems__(self, indices) -> dict[str, torch.Tensor]:
        idx = self.index[np.asarray(indices, dtype=np.int64)]
        g = self.base[idx[:, 0]] + idx[:, 1]
        x = self.features[g[:, None] + self.spec.offsets[None, :]]
        return {
            "x": torch.from_numpy(x),
            "y": torch.from_numpy(self.targets[g]),
            "rec": torch.from_numpy(idx[:, 0].copy()),
            "t": torch.from_numpy(idx[:, 1].copy()),
        }

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        batch = self.__getitems__([i])
        return {k: v[0] for k, v in batch.items()}
