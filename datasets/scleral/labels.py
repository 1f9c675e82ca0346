"""Safe / dangerous labels of the scleral early-warning task (the paper's labelling rule)."""

from __future__ import annotations

import numpy as np


def force_magnitude(force_mN: np.ndarray) -> np.ndarray:
    """|F| of (T, 2) scleral force, mN -> (T,)."""
    return np.hypot(force_mN[:, 0], force_mN[:, 1])


def peak_force_mN(force_mN: np.ndarray) -> float:
    """The largest |F| (mN) of a recording's (T, 2) force: the manifest's ``peak_force_mN``, on which
    the validation split is stratified (a trial that crosses the unsafe level or not)."""
    return float(force_magnitude(force_mN).max()) if len(force_mN) else 0.0


def future_exceed_fraction(magnitude: np.ndarray, threshold: float, horizon: int) -> np.ndarray:
    """Fraction of the samples in (t, t + horizon] above ``threshold``; NaN where the window runs
    past the end. (T,) -> (T,)."""
    above = np.concatenate([[0], np.cumsum(magnitude > threshold)])
    n = len(magnitude)
    frac = np.full(n, np.nan)
    t = np.arange(n - horizon)
    frac[: n - horizon] = (above[t + horizon + 1] - above[t + 1]) / horizon
    return frac


def warning_labels(magnitude: np.ndarray, threshold: float, horizon: int, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """Label 1 (dangerous) at t when more than ``fraction`` of (t, t + horizon] is above
    ``threshold``. Returns (labels int8 (T,), valid bool (T,)); invalid where the future is cut off."""
    frac = future_exceed_fraction(magnitude, threshold, horizon)
    valid = np.isfinite(frac)
    labels = np.zeros(len(magnitude), dtype=np.int8)
    labels[valid] = frac[valid] > fraction
    return labels, valid
