"""Suture figures: ground truth vs estimate over a sequence (the paper's Fig. 6 / 8) and the error
against the distance of the test view from the nearest training view."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from pipelines.families.suture.metrics import LABELS
from pipelines.plots import plt, save_figure


def plot_traces(table: pd.DataFrame, rec_ids: list[str], methods: list[str], path: str | Path, title: str = "") -> Path:
    """One panel per sequence: the load cell's force and each method's estimate over time."""
    n = max(1, len(rec_ids))
    fig, ax = plt.subplots(n, 1, figsize=(8, 2.3 * n), squeeze=False)
    for i, rid in enumerate(rec_ids):
        g = table[table["recording_id"] == rid]
        a = ax[i, 0]
        a.plot(g["t_s"], g["force_true"], color="k", lw=1.4, label="ground truth (load cell)")
        for m in methods:
            a.plot(g["t_s"], g[f"pred_{m}"], lw=1.0, ls="--" if m != "proposed" else "-", label=LABELS.get(m, m))
        r = g.iloc[0]
        a.set_title(f"{rid}: {r['skin']}, condition {int(r['condition'])}, view {int(r['view_deg'])} deg", fontsize=8)
        a.set_ylabel("tension (N)")
    ax[-1, 0].set_xlabel("time (s)")
    ax[0, 0].legend(fontsize=6, loc="upper left")
    fig.suptitle(title, fontsize=9)
    return save_figure(fig, path)


def plot_error_vs_view(points: pd.DataFrame, path: str | Path, title: str = "") -> Path:
    """RMSE (N) per test view against its distance (deg) from the nearest training view, one line
    per method; ``points`` has columns method, view_deg, distance_deg, rmse."""
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    for m, g in points.groupby("method", sort=False):
        g = g.sort_values(["distance_deg", "view_deg"])
        ax.plot(g["distance_deg"], g["rmse"], marker="o", lw=1.0, label=LABELS.get(m, m))
    ax.set_xlabel("distance of the test view from the nearest training view (deg)")
    ax.set_ylabel("RMSE (N)")
    ax.legend(fontsize=6)
    ax.set_title(title, fontsize=9)
    return save_figure(fig, path)
