"""Metrics of the suture family: RMSE and Max-AE (N) of each method over a fold's test frames,
pooled, per view and per skin x condition, with the distance of each test view from the nearest
training view (deg)."""

from __future__ import annotations

import numpy as np
import pandas as pd

# method (as the tables name it) -> the stage that makes its predictions
METHODS = {"proposed": "proposed", "comparison1": "comparison1", "comparison2": "encoder", "comparison3": "comparison3",
           "mean": "mean", "ridge_position": "ridge_position", "lstm_position": "lstm_position",
           "proposed_imagenet": "proposed_imagenet", "comparison2_imagenet": "encoder_imagenet"}
LABELS = {"proposed": "Proposed network", "comparison1": "Comparison network 1 (image + position, no LSTM)",
          "comparison2": "Comparison network 2 (image only, Inception)", "comparison3": "Comparison network 3 (image only, small CNN)",
          "mean": "Training-mean force (baseline)", "ridge_position": "Ridge on tool position (baseline)",
          "lstm_position": "LSTM on tool position alone (baseline)",
          "proposed_imagenet": "Proposed network, ImageNet Lite0 encoder (not in the paper)",
          "comparison2_imagenet": "Comparison network 2, ImageNet Lite0 (image only, not in the paper)"}
BASELINES = ("mean", "ridge_position", "lstm_position")


def rmse(err: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(err)))) if len(err) else float("nan")


def maxae(err: np.ndarray) -> float:
    return float(np.max(np.abs(err))) if len(err) else float("nan")


def view_distance(view: float, train_views: list[float]) -> float:
    """Degrees from ``view`` to the nearest training view."""
    return float(min(abs(float(view) - float(v)) for v in train_views)) if len(train_views) else float("nan")


def method_metrics(table: pd.DataFrame, methods: list[str], train_views: list[float]) -> dict[str, float]:
    """``rmse_<m>``, ``maxae_<m>`` pooled, ``.v<view>`` per view and ``.<skin>.c<condition>`` per
    cell, for every method column ``pred_<m>`` of ``table`` (one row per test frame with
    force_true, view_deg, skin, condition); ``view_distance.v<view>``; ``n_frames`` (and per view /
    cell) the frame counts, with which RMSE pools exactly over folds (``pooled_rmse``)."""
    out: dict[str, float] = {"n_frames": float(len(table))}
    for view, g in table.groupby("view_deg"):
        out[f"n_frames.v{int(view)}"] = float(len(g))
    for (skin, cond), g in table.groupby(["skin", "condition"]):
        out[f"n_frames.{skin}.c{int(cond)}"] = float(len(g))
    for m in methods:
        err = (table[f"pred_{m}"] - table["force_true"]).to_numpy()
        out[f"rmse_{m}"], out[f"maxae_{m}"] = rmse(err), maxae(err)
        for view, g in table.groupby("view_deg"):
            e = (g[f"pred_{m}"] - g["force_true"]).to_numpy()
            out[f"rmse_{m}.v{int(view)}"], out[f"maxae_{m}.v{int(view)}"] = rmse(e), maxae(e)
        for (skin, cond), g in table.groupby(["skin", "condition"]):
            e = (g[f"pred_{m}"] - g["force_true"]).to_numpy()
            out[f"rmse_{m}.{skin}.c{int(cond)}"], out[f"maxae_{m}.{skin}.c{int(cond)}"] = rmse(e), maxae(e)
    for view in sorted(table["view_deg"].unique()):
        out[f"view_distance.v{int(view)}"] = view_distance(view, train_views)
    return out


def pooled_rmse(rmses: list[float], counts: list[float]) -> float:
    """The RMSE of all frames of several folds together from each fold's RMSE and frame count:
    sqrt(sum n_f rmse_f^2 / sum n_f) (exact: the sum of squared errors is n x RMSE^2)."""
    n = np.asarray(counts, dtype=float)
    r = np.asarray(rmses, dtype=float)
    if len(r) == 0 or len(r) != len(n) or n.sum() <= 0:
        return float("nan")
    return float(np.sqrt(np.sum(n * r**2) / n.sum()))
