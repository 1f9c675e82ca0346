"""Risk levels of the perforation paper (Sec. II-D): 0 below alpha_1 f_p, 1 between, 2 from alpha_2 f_p,
with f_p the force at perforation of that demonstration; only pre-perforation samples are labelled.

A recording that never perforates has no f_p, so it has no risk level by this definition: its
samples carry ``EVENT_FREE`` instead of a level. They are kept out of training and out of the
per-level metrics and measure false alarms (level 2 raised on a trace that never perforates)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from core.errors import ConfigError

EVENT_FREE = -2  # the label of every sample of a recording without a perforation (no f_p, no level)


def risk_levels(f_hat: np.ndarray, f_p: float, alpha_1: float = 0.2, alpha_2: float = 0.4) -> np.ndarray:
    """(T,) int levels: f < a1 f_p -> 0; a1 f_p <= f < a2 f_p -> 1; f >= a2 f_p -> 2."""
    if not 0 < alpha_1 < alpha_2:
        raise ConfigError(f"need 0 < alpha_1 < alpha_2, got {alpha_1}, {alpha_2}")
    if not f_p > 0:
        raise ConfigError(f"force at perforation must be positive, got {f_p}")
    f = np.asarray(f_hat, dtype=float)
    return (f >= alpha_1 * f_p).astype(np.int64) + (f >= alpha_2 * f_p).astype(np.int64)


def pre_perforation(n_samples: int, perforation_index: int) -> np.ndarray:
    """(T,) bool mask of the samples before the perforation instant."""
    return np.arange(n_samples) < int(perforation_index)


def is_perforated(row: dict[str, Any]) -> bool:
    """Whether a manifest row is a recording with a perforation: its ``perforated`` field when set
    (the importer writes it), else whether it has a force at perforation (stores written before
    event-free recordings existed have every recording perforated)."""
    flag = row.get("perforated")
    if flag is not None and not (isinstance(flag, float) and math.isnan(flag)):
        return bool(flag)
    f_p = row.get("f_p")
    return f_p is not None and not (isinstance(f_p, float) and math.isnan(f_p))
