"""False alarms of a risk detector on recordings that never perforate.

Such a recording has no force at perforation, so no risk level (``datasets.perforation.labels``):
any level 2 the detector raises on it is a false alarm. Counted per fold as raw counts (so folds
pool exactly) and as shares / rates:

- ``false_alarm.n_recordings``: event-free recordings evaluated; ``n_alarmed``: those with at least
  one level-2 sample; ``share_recordings`` = n_alarmed / n_recordings;
- ``n_onsets``: alarms: runs of level-2 samples, two runs less than ``merge_gap_samples`` apart (a
  prediction flickering at its threshold) counting as one; ``minutes``: evaluated duration;
  ``per_min`` = onsets / minute;
- ``share_samples``: the share of evaluated samples at level 2.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

ALARM_LEVEL = 2
KEYS = ("n_recordings", "n_alarmed", "n_onsets", "minutes", "share_recordings", "per_min", "share_samples")


def alarm_onsets(t: np.ndarray, alarm: np.ndarray, merge_gap_samples: int = 0) -> int:
    """Number of alarms in one recording: runs of ``alarm`` (bool, (N,)) over the sorted sample
    indices ``t`` (N,), a run starting at most ``merge_gap_samples`` after the previous one ended
    merged into it."""
    order = np.argsort(t, kind="stable")
    t, a = np.asarray(t)[order], np.asarray(alarm, dtype=bool)[order]
    if not a.any():
        return 0
    starts = np.flatnonzero(a & ~np.concatenate([[False], a[:-1]]))
    ends = np.flatnonzero(a & ~np.concatenate([a[1:], [False]]))
    gaps = t[starts[1:]] - t[ends[:-1]]
    return 1 + int(np.sum(gaps > merge_gap_samples))


def false_alarm_metrics(table: pd.DataFrame, pred_column: str, durations_s: Mapping[str, float], prefix: str = "",
                        merge_gap_samples: int = 0) -> dict[str, float]:
    """Metrics of ``table`` (rows of event-free recordings: recording_id, t (sample index), and the
    predicted level in ``pred_column``); ``durations_s``: recording id -> evaluated duration (s).
    Empty when the table has no rows (a fold without event-free recordings logs no false alarms)."""
    if table.empty:
        return {}
    n_alarmed = n_onsets = n_alarm_samples = 0
    for _, rows in table.groupby("recording_id", sort=False):
        level2 = rows[pred_column].to_numpy() >= ALARM_LEVEL
        n_alarmed += int(level2.any())
        n_onsets += alarm_onsets(rows["t"].to_numpy(), level2, merge_gap_samples)
        n_alarm_samples += int(level2.sum())
    rec_ids = table["recording_id"].unique()
    minutes = float(sum(durations_s[r] for r in rec_ids)) / 60.0
    out = {"n_recordings": float(len(rec_ids)), "n_alarmed": float(n_alarmed), "n_onsets": float(n_onsets), "minutes": minutes,
           "share_recordings": n_alarmed / len(rec_ids), "per_min": n_onsets / minutes if minutes > 0 else float("nan"),
           "share_samples": n_alarm_samples / len(table)}
    return {f"{prefix}false_alarm.{k}": float(v) for k, v in out.items()}


def pooled_false_alarms(folds: list[Mapping[str, float]], prefix: str = "") -> dict[str, float] | None:
    """The counts of every fold summed (each recording is tested once): n_recordings, n_alarmed,
    n_onsets, minutes, share_recordings, per_min; None when no fold evaluated an event-free recording."""
    key = f"{prefix}false_alarm."
    used = [m for m in folds if m.get(key + "n_recordings", 0) > 0]
    if not used:
        return None
    tot = {k: float(sum(m.get(key + k, 0.0) for m in used)) for k in ("n_recordings", "n_alarmed", "n_onsets", "minutes")}
    tot["share_recordings"] = tot["n_alarmed"] / tot["n_recordings"]
    tot["per_min"] = tot["n_onsets"] / tot["minutes"] if tot["minutes"] > 0 else float("nan")
    return tot


def false_alarm_note(folds: list[Mapping[str, float]], prefix: str = "") -> str:
    """The sentence of a table footnote: pooled false alarms, or that none could be measured."""
    p = pooled_false_alarms(folds, prefix)
    if p is None:
        return ("False alarms not measured: no test recording is event-free (import recordings without a perforation to measure "
                "level 2 raised on a trace that never perforates).")
    return (f"False alarms (level 2 raised on a recording that never perforates): {int(p['n_alarmed'])} of {int(p['n_recordings'])} "
            f"event-free test recordings ({100 * p['share_recordings']:.0f} %), {p['per_min']:.2f} alarm onsets per minute over "
            f"{p['minutes']:.1f} min; event-free recordings are not in the per-level accuracies (they have no f_p, so no level).")
