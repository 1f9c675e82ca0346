"""Plots: warning timelines (the scleral paper's Fig. 7), calibration scatter, bar charts.
Files are written through a temporary name and renamed."""

from __future__ import annotations

import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _save(fig, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    plt.close(fig)
    os.replace(tmp, path)
    return path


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
    return _save(fig, path)


def plot_calibration(applied: np.ndarray, computed: np.ndarray, rmse: float, path: str | Path) -> Path:
    """Computed vs applied force, as the paper's Fig. 6."""
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    ax.scatter(applied, computed, s=6)
    lim = float(max(applied.max(), computed.max()))
    ax.plot([0, lim], [0, lim], "k--", lw=0.8)
    ax.set_xlabel("applied force (mN)")
    ax.set_ylabel("calculated force (mN)")
    ax.set_title(f"FBG tool validation, RMSE {rmse:.2f} mN")
    return _save(fig, path)


def plot_grouped_bars(table, index: str, columns: list[str], ylabel: str, path: str | Path, title: str = "") -> Path:
    """Grouped bar chart of ``table[columns]`` per row of ``table[index]``."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    n = len(columns)
    x = np.arange(len(table))
    for i, col in enumerate(columns):
        ax.bar(x + (i - (n - 1) / 2) * 0.8 / n, table[col].astype(float), width=0.8 / n, label=col)
    ax.set_xticks(x, table[index])
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    return _save(fig, path)


def plot_confusion(cm: np.ndarray, labels: list[str], path: str | Path, title: str = "") -> Path:
    """Confusion matrix (rows true, columns predicted): counts and row-normalised colour."""
    cm = np.asarray(cm, dtype=float)
    rows = cm.sum(axis=1, keepdims=True)
    frac = np.divide(cm, rows, out=np.zeros_like(cm), where=rows > 0)
    fig, ax = plt.subplots(figsize=(4.2, 3.8))
    im = ax.imshow(frac, cmap="Blues", vmin=0, vmax=1)
    for i in range(cm.shape[0]):
        for j in range(cm.shape[1]):
            ax.text(j, i, f"{int(cm[i, j])}\n{100 * frac[i, j]:.1f}%", ha="center", va="center", fontsize=8,
                    color="white" if frac[i, j] > 0.6 else "black")
    ax.set_xticks(range(len(labels)), labels)
    ax.set_yticks(range(len(labels)), labels)
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax, fraction=0.046, label="fraction of true class")
    return _save(fig, path)


def plot_risk_timeline(time_s: np.ndarray, force: np.ndarray, f_hat: np.ndarray, f_p: float, alphas: tuple[float, float],
                       true_level: np.ndarray, pred_level: np.ndarray, k_hat: np.ndarray, path: str | Path, title: str = "") -> Path:
    """Force with the risk thresholds, true vs predicted level, RLS stiffness (the paper's Fig. 9)."""
    fig, axes = plt.subplots(3, 1, figsize=(11, 6.5), sharex=True, gridspec_kw={"height_ratios": [2.2, 1, 1]})
    ax = axes[0]
    ax.plot(time_s, force, lw=0.5, color="0.6", label="measured force")
    ax.plot(time_s, f_hat, lw=0.9, color="tab:red", label="Kalman smoother")
    for a, ls in zip(alphas, ("--", "-."), strict=True):
        ax.axhline(a * f_p, color="k", ls=ls, lw=0.7, label=f"{a:g} f_p")
    ax.set_ylabel("force (N)")
    ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    axes[1].step(time_s, true_level, where="post", lw=1.0, label="true level")
    axes[1].step(time_s, pred_level, where="post", lw=0.8, ls="--", label="predicted")
    axes[1].set_yticks([0, 1, 2])
    axes[1].set_ylabel("risk level")
    axes[1].legend(loc="upper left", fontsize=8)
    axes[2].plot(time_s, k_hat, lw=0.6, color="tab:purple")
    lo, hi = np.percentile(k_hat, [1, 99]) if len(k_hat) else (0, 1)
    axes[2].set_ylim(lo - 0.1 * abs(lo), hi + 0.1 * abs(hi))
    axes[2].set_ylabel("k_hat (N/mm)")
    axes[2].set_xlabel("time (s)")
    return _save(fig, path)


def plot_exploration_session(time_s: np.ndarray, force: np.ndarray, f_p: float, level: np.ndarray | None, depth: np.ndarray,
                             path: str | Path, title: str = "") -> Path:
    """One exploration session: force vs f_p, depth, and the controller's level (the paper's Fig. 10)."""
    n = 3 if level is not None else 2
    fig, axes = plt.subplots(n, 1, figsize=(11, 2.2 * n), sharex=True)
    axes[0].plot(time_s, force, lw=0.6)
    axes[0].axhline(f_p, color="tab:red", ls="--", lw=0.8, label="f_p (perforation)")
    axes[0].set_ylabel("force (N)")
    axes[0].legend(loc="upper left", fontsize=8)
    axes[0].set_title(title)
    axes[1].plot(time_s, depth, lw=0.8, color="tab:green")
    axes[1].set_ylabel("depth (mm)")
    if level is not None:
        axes[2].step(time_s, level, where="post", lw=0.8, color="tab:orange")
        axes[2].set_yticks([0, 1, 2], ["0: motion, no feedback", "1: motion + feedback", "2: motion stopped"], fontsize=7)
    axes[-1].set_xlabel("time (s)")
    return _save(fig, path)


def plot_force_crops(table, rec_ids: list[str], axes: list[str], crop_s: float, path: str | Path, title: str = "") -> Path:
    """Ground truth vs prediction over a ``crop_s`` crop of each recording (the palpation paper's
    Fig. 4 / 5): one row per recording, one column per force axis."""
    n = max(1, len(rec_ids))
    fig, ax = plt.subplots(n, len(axes), figsize=(5 * len(axes) + 3, 2.3 * n), squeeze=False)
    for i, rid in enumerate(rec_ids):
        g = table[table["recording_id"] == rid]
        g = g[g["t_s"] < g["t_s"].min() + crop_s]
        for j, a in enumerate(axes):
            ax[i, j].plot(g["t_s"], g[f"{a}_true"], color="k", lw=1.0, label="gt")
            ax[i, j].plot(g["t_s"], g[f"{a}_pred"], color="tab:red", lw=1.0, ls="--", label="predicted")
            ax[i, j].set_ylabel(f"{a.upper()} (N)")
            ax[i, j].set_title(f"{rid}", fontsize=8)
            ax[i, j].legend(fontsize=7, loc="upper right")
    for j in range(len(axes)):
        ax[-1, j].set_xlabel("time (s)")
    fig.suptitle(title, fontsize=9)
    return _save(fig, path)
