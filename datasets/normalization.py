"""Zero-mean, unit-variance statistics, fit on the training recordings of a fold only."""

from __future__ import annotations

import numpy as np


def fit_standardizer(features: np.ndarray, eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel mean and SD of (N, C) samples; SD floored at ``eps``."""
    mean = features.mean(axis=0)
    std = np.maximum(features.std(axis=0), eps)
    return mean.astype(np.float32), std.astype(np.float32)
