"""Fourier-method resampling of every stream of a recording to one common rate (6 Hz by default:
360 points per 60-s recording), after aligning the streams' start times as the paper does."""

from __future__ import annotations

import numpy as np
from scipy.signal import resample

from core.errors import DataValidationError


def common_length(durations: dict[str, float], rate_hz: float, tolerance_s: float, file: str, rec_id: str) -> tuple[int, float]:
    """Samples at ``rate_hz`` over the shortest stream; unequal durations beyond the tolerance fail."""
    lo, hi = min(durations.values()), max(durations.values())
    if hi - lo > tolerance_s:
        longest, shortest = max(durations, key=durations.get), min(durations, key=durations.get)
        raise DataValidationError(file, f"stream durations differ by {hi - lo:.3f} s > tolerance {tolerance_s} s "
                                        f"('{longest}' {hi:.3f} s vs '{shortest}' {lo:.3f} s)", rec_id, shortest)
    return max(1, int(np.floor(lo * rate_hz * (1 + 1e-9) + 1e-9))), lo  # tolerate rounding of the last timestamp


def fourier_resample(x: np.ndarray, t: np.ndarray, duration_s: float, n_out: int) -> np.ndarray:
    """Stream ``x`` (T, ...) sampled at times ``t`` (starting at 0) -> (n_out, ...) over [0, duration):
    the stream is cut to the common duration, then resampled by the Fourier method."""
    keep = t < duration_s - 1e-9
    x = np.asarray(x[keep], dtype=np.float64)
    if len(x) == n_out:
        return x.astype(np.float32)
    return resample(x, n_out, axis=0).astype(np.float32)
