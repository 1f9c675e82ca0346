"""Scleral warning metrics of a prediction table: pooled and per user (alpha, beta, warning time,
false alarms, precision / recall / F1, AUROC), and the per-recording streams the plots show."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import torch

from datasets.scleral.datamodule import WarningTaskSpec
from pipelines.metrics.warning import EventCounts, classification_metrics, event_counts, hold_status


def collect_predictions(preds: list[dict[str, torch.Tensor]], rec_ids: list[str]) -> pd.DataFrame:
    """Lightning ``predict`` outputs -> one row per evaluated window (recording_id, t, prob, y)."""
    cat = {k: torch.cat([p[k] for p in preds]).cpu().numpy() for k in ("prob", "y", "rec", "t")}
    return pd.DataFrame({"recording_id": np.array(rec_ids)[cat["rec"]], "t": cat["t"], "prob": cat["prob"], "y": cat["y"].astype(int)})


def evaluate_predictions(
    table: pd.DataFrame, magnitudes: dict[str, np.ndarray], spec: WarningTaskSpec, merge_gap: int, manifest: pd.DataFrame,
    cut: float = 0.5,
) -> tuple[dict[str, float], dict[str, dict[str, Any]]]:
    """Pooled and per-user warning metrics of a prediction table; per-recording streams for plots."""
    users = manifest.set_index("recording_id")["user"].astype(str)
    per_user: dict[str, EventCounts] = {}
    streams: dict[str, dict[str, Any]] = {}
    total = EventCounts()
    for rid, rows in table.groupby("recording_id", sort=True):
        mag = magnitudes[rid]
        ends = rows["t"].to_numpy()
        lo, hi = int(ends.min()), min(len(mag), int(ends.max()) + spec.eval_step)
        warn = hold_status(len(mag), ends, rows["prob"].to_numpy() > cut)[lo:hi]
        prob = np.interp(np.arange(lo, hi), ends, rows["prob"].to_numpy())
        counts = event_counts(mag[lo:hi], warn, spec.sample_rate_hz, spec.threshold_mN, spec.horizon, merge_gap)
        total = total + counts
        per_user[users[rid]] = per_user.get(users[rid], EventCounts()) + counts
        streams[rid] = {"lo": lo, "hi": hi, "warning": warn, "prob": prob, "magnitude": mag[lo:hi]}
    metrics = total.summary()
    metrics.update(classification_metrics(table["y"].to_numpy(), table["prob"].to_numpy(), cut))
    metrics["n_windows"] = float(len(table))
    for user, counts in sorted(per_user.items()):
        s = counts.summary()
        for key in ("alpha", "beta", "warning_time_median_s", "false_alarms_per_min"):
            metrics[f"{key}.{user}"] = s[key]
    return metrics, streams
