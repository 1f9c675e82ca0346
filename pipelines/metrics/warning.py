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


def event_counts(
    magnitude: np.ndarray, warning: np.ndarray, fs: float, threshold: float, lookback: int, merge_gap: int, reaction: int = 0
) -> EventCounts:
    """Event-level counts of one recording's span. ``magnitude``, ``warning``: (T,) aligned;
    ``lookback``, ``merge_gap``, ``reaction``: samples at ``fs`` (see the module docstring)."""
    magnitude = np.asarray(magnitude, float)
    warning = np.asarray(warning, bool)
    if magnitude.shape != warning.shape:
        raise ValueError(f"magnitude {magnitude.shape} and warning {warning.shape} differ in shape")
    events = unsafe_events(magnitude, threshold, merge_gap)
    wruns = runs(warning)
    run_of = np.full(len(warning), -1)
    for i, (s, e) in enumerate(wruns):
        run_of[s:e] = i
    leads: list[int] = []
    prev_end = 0
    for onset, end in events:
        lo = max(prev_end, onset - lookback, 0)
        hits = np.flatnonzero(warning[lo:onset])  # strictly before the onset
        if len(hits):
            j = lo + hits[-1]
            start = max(lo, wruns[run_of[j]][0])
            leads.append(int(onset - start))
        prev_end = end
    unsafe = magnitude > threshold
    csum = np.concatenate([[0], np.cumsum(unsafe)])
    false = 0
    for s, e in wruns:
        hi = min(len(unsafe), e + lookback)
        if csum[hi] - csum[s] == 0:
            false += 1
    return EventCounts(
        n_samples=len(magnitude), n_unsafe=int(unsafe.sum()), n_events=len(events), n_predicted=len(leads),
        n_react=sum(lead >= reaction for lead in leads), n_warned=int(warning.sum()), n_warnings=len(wruns), n_false_alarms=false,
        warning_times_s=[lead / fs for lead in leads], duration_s=len(magnitude) / fs,
    )


def hold_status(n_samples: int, ends: np.ndarray, status: np.ndarray) -> np.ndarray:
    """Zero-order hold of statuses emitted at sample indices ``ends`` over a (T,) stream; False
    before the first emission."""
    ends = np.asarray(ends)
    order = np.argsort(ends, kind="stable")
    ends, status = ends[order], np.asarray(status, bool)[order]
    last = np.searchsorted(ends, np.arange(n_samples), side="right") - 1
    out = np.zeros(n_samples, dtype=bool)
    out[last >= 0] = status[last[last >= 0]]
    return out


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
