"""Early-warning metrics (alpha: unsafe time share, beta: predicted share of unsafe events, early warning time) plus the ones that
keep beta honest (false-alarm rate, precision, recall, F1, AUROC).

Definitions (all on one recording's evaluated span, samples at ``fs`` Hz):

- unsafe sample: |F| > threshold.
- unsafe event: a maximal run of unsafe samples; runs separated by fewer than ``merge_gap``
  samples are one event (sensor noise near the threshold does not split an event). Its onset is
  the first unsafe sample.
- alpha (Metric I): unsafe samples / all samples (the unsafe time fraction).
- warning: the predictor's status at each sample (held between the 40 Hz emissions).
- look-back H: ONE interval for every predictor (``events.lookback_ms`` of the dataset config),
  independent of a model's label horizon, so that the beta of a 250 ms and a 500 ms model compare.
- predicted event: some warning sample lies in [onset - H, onset), strictly before the onset (the
  interval starts no earlier than the end of the previous event). A warning run that begins at
  the onset sample is a reaction, not a prediction: an instantaneous alarm at the unsafe
  threshold predicts nothing.
- beta (Metric II): predicted events / events.
- early warning time (lead, Metric III) of a predicted event: onset minus the start of the warning
  run holding the last warning sample before the onset in the look-back interval, the start
  clipped to the interval, so it lies in [1 / fs, H].
- beta_react: events predicted with a lead >= the user's reaction time ``reaction`` (samples;
  ``events.reaction_ms``), over all events: the share of warnings a user could act on in time.
- false alarm: a warning run with no unsafe sample from its start to H after its end; the
  false-alarm rate is false alarms per minute of evaluated time. A per-run count does not penalise
  long warnings (an always-on warning has none): ``warning_share``, the share of samples warned,
  and precision keep that visible.
- precision / recall / F1 / AUROC: per evaluated window against the label (dangerous when more
  than the fraction of (t, t + horizon] is unsafe), by scikit-learn at probability 0.5.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from sklearn.metrics import f1_score, precision_score, recall_score, roc_auc_score

from core.errors import ConfigError


def runs(mask: np.ndarray) -> np.ndarray:
    """(n, 2) [start, end) of the maximal True runs of a boolean (T,) array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(np.int8))
    return np.stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1)], axis=1)


def unsafe_events(magnitude: np.ndarray, threshold: float, merge_gap: int) -> np.ndarray:
    """(n, 2) [onset, end) of unsafe events, runs closer than ``merge_gap`` samples merged."""
    r = runs(np.asarray(magnitude) > threshold)
    if len(r) == 0:
        return r
    merged = [list(r[0])]
    for s, e in r[1:]:
        if s - merged[-1][1] < merge_gap:
            merged[-1][1] = e
        else:
            merged.append([s, e])
    return np.array(merged, dtype=np.int64)


@dataclass
class EventCounts:
    """Event-level results of one or more recordings (sums; warning times listed)."""

    n_samples: int = 0
    n_unsafe: int = 0
    n_events: int = 0
    n_predicted: int = 0
    n_react: int = 0
    n_warned: int = 0
    n_warnings: int = 0
    n_false_alarms: int = 0
    warning_times_s: list[float] = field(default_factory=list)
    duration_s: float = 0.0

    def __add__(self, other: "EventCounts") -> "EventCounts":
        return EventCounts(
            self.n_samples + other.n_samples, self.n_unsafe + other.n_unsafe, self.n_events + other.n_events,
            self.n_predicted + other.n_predicted, self.n_react + other.n_react, self.n_warned + other.n_warned,
            self.n_warnings + other.n_warnings,
            self.n_false_alarms + other.n_false_alarms, self.warning_times_s + other.warning_times_s,
            self.duration_s + other.duration_s,
        )

    def summary(self) -> dict[str, float]:
        wt = np.array(self.warning_times_s)
        minutes = self.duration_s / 60.0
        return {
            "alpha": self.n_unsafe / self.n_samples if self.n_samples else float("nan"),
            "beta": self.n_predicted / self.n_events if self.n_events else float("nan"),
            "beta_react": self.n_react / self.n_events if self.n_events else float("nan"),
            "n_events": float(self.n_events),
            "n_predicted": float(self.n_predicted),
            "warning_time_median_s": float(np.median(wt)) if len(wt) else float("nan"),
            "warning_time_mean_s": float(np.mean(wt)) if len(wt) else float("nan"),
            "warning_time_sd_s": float(np.std(wt, ddof=1)) if len(wt) > 1 else float("nan"),
            "false_alarms_per_min": self.n_false_alarms / minutes if minutes else float("nan"),
            "n_false_alarms": float(self.n_false_alarms),
            "n_warnings": float(self.n_warnings),
            "warnings_per_min": self.n_warnings / minutes if minutes else float("nan"),
            "warning_share": self.n_warned / self.n_samples if self.n_samples else float("nan"),
        }


class RecordingEvents:
    """The part of ``event_counts`` that does not depend on the warning: one recording span's unsafe
    events and cumulative unsafe-sample count, so that many warnings (an operating curve's cuts) are
    scored against it at the cost of a few array operations each."""

    def __init__(self, magnitude: np.ndarray, fs: float, threshold: float, lookback: int, merge_gap: int) -> None:
        self.magnitude = np.asarray(magnitude, float)
        self.fs, self.lookback = float(fs), int(lookback)
        self.events = unsafe_events(self.magnitude, threshold, merge_gap)            # (n, 2) [onset, end)
        unsafe = self.magnitude > threshold
        self.n_unsafe = int(unsafe.sum())
        self._csum = np.concatenate([[0], np.cumsum(unsafe)])
        onsets = self.events[:, 0] if len(self.events) else np.zeros(0, np.int64)
        prev_end = np.concatenate([[0], self.events[:-1, 1]]) if len(self.events) else np.zeros(0, np.int64)
        self._onsets = onsets
        self._lo = np.maximum(np.maximum(prev_end, onsets - self.lookback), 0)       # each event's look-back start

    def count(self, warning: np.ndarray, reaction: int = 0) -> EventCounts:
        """Event-level counts of ``warning`` (T,) bool on this span (see the module docstring)."""
        warning = np.asarray(warning, bool)
        n = len(self.magnitude)
        if warning.shape != self.magnitude.shape:
            raise ConfigError(f"magnitude {self.magnitude.shape} and warning {warning.shape} differ in shape")
        wruns = runs(warning)
        starts = wruns[:, 0]
        leads = np.zeros(0, np.int64)
        if len(self._onsets) and len(starts):
            # the last warning sample strictly before each onset, and the start of its run
            last = np.maximum.accumulate(np.where(warning, np.arange(n), -1))
            j = np.where(self._onsets > 0, last[np.maximum(self._onsets - 1, 0)], -1)
            hit = j >= self._lo
            run_start = starts[np.searchsorted(starts, j[hit], side="right") - 1]
            leads = self._onsets[hit] - np.maximum(self._lo[hit], run_start)
        hi = np.minimum(n, wruns[:, 1] + self.lookback)
        false = int(np.count_nonzero(self._csum[hi] - self._csum[starts] == 0))
        return EventCounts(
            n_samples=n, n_unsafe=self.n_unsafe, n_events=len(self.events), n_predicted=len(leads),
            n_react=int(np.count_nonzero(leads >= reaction)), n_warned=int(warning.sum()), n_warnings=len(wruns),
            n_false_alarms=false, warning_times_s=[int(lead) / self.fs for lead in leads], duration_s=n / self.fs,
        )


def event_counts(
    magnitude: np.ndarray, warning: np.ndarray, fs: float, threshold: float, lookback: int, merge_gap: int, reaction: int = 0
) -> EventCounts:
    """Event-level counts of one recording's span. ``magnitude``, ``warning``: (T,) aligned;
    ``lookback``, ``merge_gap``, ``reaction``: samples at ``fs`` (see the module docstring)."""
    magnitude, warning = np.asarray(magnitude, float), np.asarray(warning, bool)
    if magnitude.shape != warning.shape:
        raise ConfigError(f"magnitude {magnitude.shape} and warning {warning.shape} differ in shape")
    return RecordingEvents(magnitude, fs, threshold, lookback, merge_gap).count(warning, reaction)


class HeldStatus:
    """``hold_status`` for one set of emission indices, precomputed: ``(statuses)`` gives the (T,)
    held stream of any statuses emitted at those indices (one per cut of an operating curve)."""

    def __init__(self, n_samples: int, ends: np.ndarray) -> None:
        ends = np.asarray(ends)
        self._order = np.argsort(ends, kind="stable")
        last = np.searchsorted(ends[self._order], np.arange(n_samples), side="right") - 1
        self._held = last >= 0
        self._last = last[self._held]
        self.n_samples = int(n_samples)

    def __call__(self, status: np.ndarray) -> np.ndarray:
        out = np.zeros(self.n_samples, dtype=bool)
        out[self._held] = np.asarray(status, bool)[self._order][self._last]
        return out


def hold_status(n_samples: int, ends: np.ndarray, status: np.ndarray) -> np.ndarray:
    """Zero-order hold of statuses emitted at sample indices ``ends`` over a (T,) stream; False
    before the first emission."""
    return HeldStatus(n_samples, ends)(status)


def classification_metrics(y_true: np.ndarray, prob: np.ndarray, cut: float = 0.5) -> dict[str, float]:
    """Window-level precision, recall, F1 (at ``cut``) and AUROC, by scikit-learn."""
    y_true = np.asarray(y_true).astype(int)
    pred = (np.asarray(prob) > cut).astype(int)
    out = {
        "precision": float(precision_score(y_true, pred, zero_division=0)),
        "recall": float(recall_score(y_true, pred, zero_division=0)),
        "f1": float(f1_score(y_true, pred, zero_division=0)),
        "positive_rate": float(y_true.mean()) if len(y_true) else float("nan"),
    }
    out["auroc"] = float(roc_auc_score(y_true, prob)) if len(np.unique(y_true)) == 2 else float("nan")
    return out
