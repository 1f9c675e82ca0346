"""Scleral figures: warning timelines (the paper's Fig. 7) and the FBG calibration scatter (Fig. 6)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.plots import plt, save_figure


def plot_warning_timeline(
    time_s: np.ndarray, magnitude: np.ndarray, warning: np.ndarray, threshold: float, events: np.ndarray,
    path: str | Path, title: str = "", prob: np.ndarray | None = None,
) -> Path:
    """Force trace with the safety threshold, unsafe events (red spans) and warnings (orange band)."""
    fig, ax = plt.subplots(figsize=(11, 3.6))
    ax.plot(time_s, magnitude, lw=0.8, color="tab:blue", label="|F| scleral force")
    ax.axhline(threshold, color="k", ls="--", lw=0.8, label=f"threshold {threshold:.0f} mN")
    for onset, end in events:
        ax.axvspan(time_s[onset], time_s[min(end, len(time_s) - 1)], color="tab:red", alpha=0.25, lw=0)
    top = max(float(np.max(magnitude)) * 1.05, threshold * 1.2)
    ax.fill_between(time_s, top * 0.97, top, where=np.asarray(warning, bool), color="tab:orange", step="post", label="warning")
    ax.axvspan(0, 0, color="tab:red", alpha=0.25, label="unsafe event")  # legend entry only
    handles, labels = ax.get_legend_handles_labels()
    if prob is not None:
        ax2 = ax.twinx()
        ax2.plot(time_s, prob, lw=0.6, color="tab:green", alpha=0.7, label="p(dangerous)")
        ax2.set_ylim(0, 1)
        ax2.set_ylabel("p(dangerous)")
        h2, l2 = ax2.get_legend_handles_labels()
        handles, labels = handles + h2, labels + l2
    ax.set_ylim(0, top)
    ax.set_xlim(float(time_s[0]), float(time_s[-1]))
    ax.set_xlabel("time (s)")
    ax.set_ylabel("force (mN)")
    ax.set_title(title)
    ax.legend(handles, labels, loc="upper left", fontsize=8)
    return save_figure(fig, path)


def plot_calibration(applied: np.ndarray, computed: np.ndarray, rmse: float, path: str | Path) -> Path:
    """Computed vs applied force, as the paper's Fig. 6."""
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.scatter(applied, computed, s=6)
    lim = float(max(applied.max(), computed.max()))
    ax.plot([0, lim], [0, lim], "k--", lw=0.8)
    ax.set_xlabel("applied force (mN)")
    ax.set_ylabel("calculated force (mN)")
    ax.set_title(f"FBG tool validation, RMSE {rmse:.2f} mN")
    return save_figure(fig, path)


def plot_operating_curves(curves: dict[str, "object"], path: str | Path, target_fa_per_min: float, max_fa_per_min: float = 30.0) -> Path:
    """beta, beta_react and median lead (s) against false alarms per minute, one line per predictor;
    ``curves``: name -> DataFrame of ``evaluation.operating_curve`` (one row per decision threshold)."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2), sharex=True)
    for name, df in curves.items():
        d = df.sort_values("false_alarms_per_min")
        for ax, key in zip(axes, ("beta", "beta_react", "warning_time_median_s"), strict=True):
            ax.plot(d["false_alarms_per_min"], d[key], marker=".", ms=3, lw=1, label=name)
    for ax, label in zip(axes, ("beta (warned strictly before onset)", "beta_react (lead >= reaction time)", "median lead (s)"), strict=True):
        ax.axvline(target_fa_per_min, color="k", ls=":", lw=0.8)
        ax.set_xlim(0, max_fa_per_min)
        ax.set_xlabel("false alarms per minute")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle("Operating curves over the decision threshold (test recordings pooled over folds; cuts on the rising branch)")
    return save_figure(fig, path)
