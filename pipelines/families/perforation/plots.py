"""Perforation figures: risk timelines (the paper's Fig. 9) and exploration sessions (Fig. 10)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipelines.plots import plt, save_figure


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
    return save_figure(fig, path)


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
    return save_figure(fig, path)
