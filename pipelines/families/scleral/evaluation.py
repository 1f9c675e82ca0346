"""Scleral warning metrics of a prediction table: pooled and per user (alpha, beta, beta_react, warning
time, false alarms, precision / recall / F1, AUROC), the per-recording streams the plots show, and
the operating curve of a predictor over its decision threshold.

A prediction table has one row per evaluated window: recording_id, t (the window's last sample),
prob (the model's probability; the decision is prob > cut), score (the decision statistic in the
predictor's own units: the probability of a network, mN for the force baselines), y (the label).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
import torch

from datasets.scleral.datamodule import WarningTaskSpec, ms_to_samples
from pipelines.metrics.warning import EventCounts, HeldStatus, RecordingEvents, classification_metrics, event_counts, hold_status


@dataclass(frozen=True)
class EventScoring:
    """How events are scored, in samples at the stream rate: the common look-back, the merge gap and
    the reaction time (``events`` of the dataset config)."""

    lookback: int
    merge_gap: int
    reaction: int

    @classmethod
    def from_config(cls, events_cfg: Any, sample_rate_hz: float) -> "EventScoring":
        return cls(
            lookback=ms_to_samples(events_cfg.lookback_ms, sample_rate_hz),
            merge_gap=ms_to_samples(events_cfg.merge_gap_ms, sample_rate_hz),
            reaction=ms_to_samples(events_cfg.reaction_ms, sample_rate_hz),
        )


def collect_predictions(preds: list[dict[str, torch.Tensor]], rec_ids: list[str]) -> pd.DataFrame:
    """Lightning ``predict`` outputs -> one row per evaluated window (recording_id, t, prob, score, y)."""
    keys = ("prob", "y", "rec", "t") + (("score",) if "score" in preds[0] else ())
    cat = {k: torch.cat([p[k] for p in preds]).cpu().numpy() for k in keys}
    return pd.DataFrame({
        "recording_id": np.array(rec_ids)[cat["rec"]], "t": cat["t"], "prob": cat["prob"],
        "score": cat.get("score", cat["prob"]), "y": cat["y"].astype(int),
    })


def _spans(table: pd.DataFrame, magnitudes: dict[str, np.ndarray], eval_step: int) -> dict[str, tuple[np.ndarray, int, int, pd.DataFrame]]:
    """Per recording: window ends, evaluated span [lo, hi) and its rows."""
    out = {}
    for rid, rows in table.groupby("recording_id", sort=True):
        ends = rows["t"].to_numpy()
        out[rid] = (ends, int(ends.min()), min(len(magnitudes[rid]), int(ends.max()) + eval_step), rows)
    return out


def evaluate_predictions(
    table: pd.DataFrame, magnitudes: dict[str, np.ndarray], spec: WarningTaskSpec, scoring: EventScoring, manifest: pd.DataFrame,
    cut: float = 0.5,
) -> tuple[dict[str, float], dict[str, dict[str, Any]]]:
    """Pooled and per-user warning metrics of a prediction table (warning: prob > ``cut``); per-recording streams for plots."""
    users = manifest.set_index("recording_id")["user"].astype(str)
    per_user: dict[str, EventCounts] = {}
    streams: dict[str, dict[str, Any]] = {}
    total = EventCounts()
    for rid, (ends, lo, hi, rows) in _spans(table, magnitudes, spec.eval_step).items():
        mag = magnitudes[rid]
        warn = hold_status(len(mag), ends, rows["prob"].to_numpy() > cut)[lo:hi]
        prob = np.interp(np.arange(lo, hi), ends, rows["prob"].to_numpy())
        counts = event_counts(mag[lo:hi], warn, spec.sample_rate_hz, spec.threshold_mN, scoring.lookback, scoring.merge_gap, scoring.reaction)
        total = total + counts
        per_user[users[rid]] = per_user.get(users[rid], EventCounts()) + counts
        streams[rid] = {"lo": lo, "hi": hi, "warning": warn, "prob": prob, "magnitude": mag[lo:hi]}
    metrics = total.summary()
    metrics.update(classification_metrics(table["y"].to_numpy(), table["prob"].to_numpy(), cut))
    if "score" in table:  # AUROC of the decision statistic (a saturated sigmoid of a force baseline ties)
        metrics["auroc"] = classification_metrics(table["y"].to_numpy(), table["score"].to_numpy())["auroc"]
    metrics["n_windows"] = float(len(table))
    rec_user = table["recording_id"].map(users)
    for user, counts in sorted(per_user.items()):
        s = counts.summary()
        for key in ("alpha", "beta", "beta_react", "warning_time_median_s", "false_alarms_per_min"):
            metrics[f"{key}.{user}"] = s[key]
        rows = table[rec_user == user]
        metrics[f"f1.{user}"] = classification_metrics(rows["y"].to_numpy(), rows["prob"].to_numpy(), cut)["f1"]
    return metrics, streams


def score_cuts(scores: np.ndarray, n_cuts: int) -> np.ndarray:
    """Distinct decision thresholds in a predictor's own scale: ``n_cuts`` evenly spaced quantiles of
    the scores plus ``n_cuts`` quantiles geometrically closer to the top (1 - 1e-4 ... 0.5), where a
    warning's operating points lie (warnings are rare)."""
    s = np.asarray(scores, float)
    q = np.concatenate([np.linspace(0.0, 1.0, n_cuts), 1.0 - np.geomspace(1e-4, 0.5, n_cuts)])
    return np.unique(np.quantile(s, q))


def operating_curve(
    table: pd.DataFrame, magnitudes: dict[str, np.ndarray], spec: WarningTaskSpec, scoring: EventScoring, cuts: np.ndarray,
) -> pd.DataFrame:
    """One row per cut (warning: score > cut): beta, beta_react, median lead (s), false alarms / min,
    warnings / min, pooled over the table's recordings."""
    # per recording once: the hold of its window ends and its unsafe events (neither depends on the cut)
    spans = [(HeldStatus(len(magnitudes[rid]), ends), lo, hi, r["score"].to_numpy(),
              RecordingEvents(magnitudes[rid][lo:hi], spec.sample_rate_hz, spec.threshold_mN, scoring.lookback, scoring.merge_gap))
             for rid, (ends, lo, hi, r) in _spans(table, magnitudes, spec.eval_step).items()]
    rows = []
    for cut in np.asarray(cuts, float):
        total = EventCounts()
        for held, lo, hi, score, events in spans:
            total = total + events.count(held(score > cut)[lo:hi], scoring.reaction)
        s = total.summary()
        rows.append({"cut": float(cut), **{k: s[k] for k in ("beta", "beta_react", "warning_time_median_s", "false_alarms_per_min",
                                                              "warnings_per_min", "warning_share", "n_events")}})
    return pd.DataFrame(rows)


def rising_branch(curve: pd.DataFrame) -> pd.DataFrame:
    """The rows of an operating curve at or above the cut with the most false alarms, by cut. Below
    that cut warnings merge into long runs that a per-run false-alarm count no longer penalises (an
    always-on warning has no false alarm), so those cuts are not operating points."""
    c = curve.sort_values("cut")
    peak = float(c["cut"].iloc[int(np.nanargmax(c["false_alarms_per_min"].to_numpy()))])
    return c[c["cut"] >= peak]


def at_false_alarm_rate(curve: pd.DataFrame, false_alarms_per_min: float,
                        columns: tuple[str, ...] = ("beta", "beta_react", "warning_time_median_s")) -> dict[str, float]:
    """``columns`` of a (test) operating curve interpolated linearly in the false-alarm rate at
    ``false_alarms_per_min`` on its rising branch (cuts sharing a rate are averaged); NaN outside the
    rates the branch reaches. With it predictors are compared at one common TEST false-alarm rate."""
    c = rising_branch(curve)[["false_alarms_per_min", *columns]].dropna(subset=["false_alarms_per_min"])
    g = c.groupby("false_alarms_per_min", sort=True).mean()
    x = g.index.to_numpy(float)
    out = {"false_alarms_per_min": float(false_alarms_per_min)}
    inside = len(x) > 0 and x[0] <= false_alarms_per_min <= x[-1]
    for col in columns:
        out[col] = float(np.interp(false_alarms_per_min, x, g[col].to_numpy(float))) if inside else float("nan")
    return out


def cut_for_rate(curve: pd.DataFrame, false_alarms_per_min: float) -> float:
    """The most sensitive cut on the curve's rising branch (``rising_branch``) whose false-alarm rate
    is at most the target; the largest cut when no cut meets it."""
    c = rising_branch(curve)
    ok = c[c["false_alarms_per_min"] <= false_alarms_per_min]
    return float(ok["cut"].min()) if len(ok) else float(c["cut"].max())
