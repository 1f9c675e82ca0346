"""Attempts, quantisation and saturation of one perforation recording (used by the importer).

- ``quantisation_step``: the spacing of a signal's levels, estimated from the data (a depth or jaw
  signal logged in counts of 0.25 deg has a step of 0.25). Tolerances on the displacement are
  floored at a few of these steps, so one count of jitter is never read as motion.
- ``segment_attempts``: a recording as a sequence of attempts (squeeze or push cycles of the
  instrument): the displacement (``advance_sign`` x depth, median-filtered) rises and falls back by
  at least ``min_excursion`` of its range (or ``min_excursion_abs`` in its unit; never less than
  ``min_steps`` quantisation steps) once per attempt. Turning points are found with that hysteresis
  (a zigzag), so a hold that flickers by a few counts is one attempt; the boundary between two
  attempts is the middle of the rest between them (the samples within ``rest_fraction`` of the
  excursion of the lowest point). A recording that ends (or starts) pressed has its last (first)
  attempt cut off there; a recording without a cycle is one attempt.
- ``saturation_runs``: runs of a force sensor clipping at its range: at least ``min_run_ms`` of
  consecutive samples at the level (the configured ``level_N``, else the recording's largest force)
  within ``tolerance_N``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter

from core.errors import ConfigError

__all__ = ["AttemptSegmentation", "Saturation", "SATURATION_ACTIONS", "attempt_of", "quantisation_step", "saturation_runs",
           "segment_attempts", "turning_points"]

SATURATION_ACTIONS = ("refuse", "mark", "exclude")


@dataclass
class AttemptSegmentation:
    """How a recording is cut into attempts (``importer.settings.attempts``). ``segment`` false: the
    whole recording is one attempt (the importer's behaviour before attempts existed)."""

    segment: bool = True
    min_excursion: float = 0.25          # share of the recording's displacement range a cycle rises and falls by
    min_excursion_abs: float | None = None  # the same in the displacement unit (replaces the share when set)
    min_steps: float = 4.0               # the excursion is never less than this many quantisation steps
    rest_fraction: float = 0.1           # the rest between attempts: within this share of the excursion of its lowest point

    def __post_init__(self) -> None:
        if not 0 < float(self.min_excursion) <= 1:
            raise ConfigError(f"importer.settings.attempts.min_excursion must be in (0, 1], got {self.min_excursion!r}")
        if self.min_excursion_abs is not None and not float(self.min_excursion_abs) > 0:
            raise ConfigError(f"importer.settings.attempts.min_excursion_abs must be positive or null, got {self.min_excursion_abs!r}")
        if float(self.min_steps) < 0 or not 0 <= float(self.rest_fraction) < 1:
            raise ConfigError("importer.settings.attempts.min_steps must be >= 0 and rest_fraction in [0, 1)")

    def excursion(self, span: float, step: float) -> float:
        """The hysteresis (displacement unit) for a recording of displacement range ``span``."""
        base = float(self.min_excursion_abs) if self.min_excursion_abs is not None else float(self.min_excursion) * float(span)
        return max(base, float(self.min_steps) * float(step))


@dataclass
class Saturation:
    """A force sensor clipping at its range (``importer.settings.saturation``). ``action``: refuse
    (the import stops, naming file, attempt and times), mark (kept; reported in the manifest and the
    attempt report, with a warning) or exclude (the clipped attempts' samples are kept in the store
    but flagged: their attempt id is negative, and training and evaluation skip them)."""

    action: str = "mark"
    level_N: float | None = None   # the sensor's range in N (after force_scale); null: the recording's largest force
    min_run_ms: float = 5.0        # clipping: at least this long at the level ...
    tolerance_N: float = 0.0       # ... within this of it

    def __post_init__(self) -> None:
        if self.action not in SATURATION_ACTIONS:
            raise ConfigError(f"importer.settings.saturation.action must be one of {', '.join(SATURATION_ACTIONS)}, got {self.action!r}")
        if not float(self.min_run_ms) > 0 or float(self.tolerance_N) < 0:
            raise ConfigError("importer.settings.saturation.min_run_ms must be positive and tolerance_N >= 0")


def quantisation_step(x: np.ndarray) -> float:
    """The spacing of the levels of ``x`` (its unit): the 5th percentile of the gaps between its
    distinct values (values equal to 9 significant digits of the largest magnitude are one level, so
    a scale factor's rounding does not split them). 0 for a constant signal. A signal quantised at q
    gives q; a continuous one a step far below its motion, so a floor in steps costs it nothing."""
    v = np.asarray(x, dtype=float)
    v = v[np.isfinite(v)]
    if len(v) < 2:
        return 0.0
    scale = float(np.max(np.abs(v)))
    if scale == 0:
        return 0.0
    levels = np.unique(np.round(v / scale, 9))
    if len(levels) < 2:
        return 0.0
    return float(np.percentile(np.diff(levels), 5) * scale)


def turning_points(x: np.ndarray, h: float) -> list[int]:
    """Indices of the peaks of ``x`` (T,): maxima followed (and preceded, unless at the start) by a
    fall (rise) of at least ``h``; a rise of at least ``h`` still pending at the end (the recording
    ends pressed) counts as a peak at its maximum."""
    n = len(x)
    if n == 0 or not h > 0:
        return []
    peaks: list[int] = []
    mode = 0  # 0: undecided, 1: rising (tracking the maximum), -1: falling (tracking the minimum)
    hi = lo = float(x[0])
    ihi = 0
    for i in range(1, n):
        v = float(x[i])
        if mode >= 0 and v > hi:
            hi, ihi = v, i
        if mode <= 0 and v < lo:
            lo = v
        if mode >= 0 and hi - v >= h:
            peaks.append(ihi)
            mode, lo = -1, v
        elif mode <= 0 and v - lo >= h:
            mode, hi, ihi = 1, v, i
    if mode == 1:
        peaks.append(ihi)
    return peaks


def segment_attempts(depth: np.ndarray, seg: AttemptSegmentation, advance_sign: float = 1.0, step: float = 0.0,
                     median_samples: int = 5) -> tuple[list[tuple[int, int]], float]:
    """([(start, end) half-open sample ranges of the attempts, in order, covering the recording], the
    excursion used). One attempt (the whole recording) when ``seg.segment`` is false or no cycle is found."""
    n = len(depth)
    x = median_filter(np.asarray(depth, dtype=float), size=max(1, int(median_samples)), mode="nearest") * float(advance_sign)
    h = seg.excursion(float(np.ptp(x)) if n else 0.0, step)
    if not seg.segment or n < 3:
        return [(0, n)], h
    peaks = turning_points(x, h)
    if len(peaks) < 2:
        return [(0, n)], h
    bounds = [0]
    for a, b in zip(peaks[:-1], peaks[1:], strict=True):
        between = x[a:b + 1]
        rest = np.flatnonzero(between <= float(np.min(between)) + float(seg.rest_fraction) * h)
        bounds.append(a + (int(rest[0]) + int(rest[-1]) + 1) // 2)
    bounds.append(n)
    return [(int(s), int(e)) for s, e in zip(bounds[:-1], bounds[1:], strict=True)], h


def attempt_of(index: int, attempts: list[tuple[int, int]]) -> int:
    """0-based attempt holding sample ``index`` (the last one for an index at or past the end)."""
    for k, (s, e) in enumerate(attempts):
        if s <= index < e:
            return k
    return len(attempts) - 1


def saturation_runs(force_N: np.ndarray, sample_rate_hz: float, sat: Saturation) -> tuple[list[tuple[int, int]], float]:
    """([(start, end) half-open runs of clipped samples], the level in N): runs of at least
    ``sat.min_run_ms`` (2 samples or more) at ``sat.level_N`` (or the recording's largest force) within
    ``sat.tolerance_N``; above a configured level counts too."""
    f = np.asarray(force_N, dtype=float)
    if len(f) == 0:
        return [], float("nan")
    level = float(sat.level_N) if sat.level_N is not None else float(np.max(f))
    eps = 1e-6 * max(1.0, abs(level))   # float32 storage of the force
    at = f >= level - float(sat.tolerance_N) - eps
    min_len = max(2, int(round(float(sat.min_run_ms) * float(sample_rate_hz) / 1000)))
    edges = np.diff(np.concatenate([[0], at.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(int(s), int(e)) for s, e in zip(starts, ends, strict=True) if e - s >= min_len], level
