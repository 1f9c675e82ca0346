"""Simulated tiny recordings: x a smooth random walk, y = tanh(2 x) + 0.3 x + noise."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from datasets.seeding import indexed_seed
from datasets.store.writer import StoreWriter

from .schema import TINY_SCHEMA

RATE_HZ = 100.0


def simulate_from_config(cfg: DictConfig, progress: bool = True) -> Path:
    size = cfg.dataset.sizes[cfg.size]
    with StoreWriter(cfg.dataset.store, TINY_SCHEMA) as writer:
        for i in range(int(size.recordings)):
            rng = np.random.default_rng(indexed_seed(int(cfg.dataset.simulate.seed), (7, i)))
            n = int(size.samples)
            x = np.cumsum(rng.normal(0, 0.1, n)).astype(np.float32)
            x = (x - x.mean()) / (x.std() + 1e-6)
            y = np.tanh(2 * x) + 0.3 * x + rng.normal(0, 0.05, n)
            writer.add(f"r{i:02d}", {"time": np.arange(n) / RATE_HZ, "x": x, "y": y}, {"subject": f"S{i % 3}", "source": "simulated"})
    return Path(cfg.dataset.store)
