"""Palpation figures: ground truth vs prediction crops (the paper's Fig. 4 / 5)."""

from __future__ import annotations

from pathlib import Path

from pipelines.plots import plt, save_figure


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
    return save_figure(fig, path)
