"""Figures of the endovascular study: guidewire tip trajectories over the phantom (the paper's
Fig. 9), operating-force traces with the detected abnormal force modes (Fig. 10), and the
distribution of operating times (Fig. 8, case III)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipelines.plots import plt, save_figure
from pipelines.statistics import rate_with_interval


def _draw_phantom(ax, phantom: Any) -> None:
    """Lumen outlines (centre line +- radius), plaques, start and target."""
    for v in phantom.vessels:
        t = v.tangents
        n = np.stack([-t[:, 1], t[:, 0]], 1)
        for side in (1, -1):
            edge = v.points + side * n * v.radius[:, None]
            ax.plot(edge[:, 0], edge[:, 1], color="0.55", lw=0.8)
    for p in getattr(phantom, "plaques", ()):
        if hasattr(p, "corners"):  # a block on the wall: its outline (4, 2) mm
            ax.add_patch(plt.Polygon(np.asarray(p.corners()), closed=True, color="tab:brown", alpha=0.6))
        else:
            ax.add_patch(plt.Circle(tuple(p.center), float(p.radius_mm), color="tab:brown", alpha=0.6))
    ax.plot(*phantom.start, "k^", ms=6, label="start")
    ax.plot(*phantom.target, "r*", ms=11, label="target")
    ax.set_aspect("equal")


def plot_trajectories(traces: dict[str, dict], labels: dict[str, str], path: str | Path, title: str = "") -> Path:
    """One panel per condition: the phantom and the tip trajectory (mm), the final wire shape if known."""
    x0, y0, x1, y1 = next(iter(traces.values()))["phantom"].extent_mm
    fig, axes = plt.subplots(1, len(traces), figsize=(5.2 * len(traces), 1.2 + 5.2 * (y1 - y0) / max(x1 - x0, 1e-9)), squeeze=False)
    for ax, (cond, tr) in zip(axes[0], traces.items(), strict=True):
        _draw_phantom(ax, tr["phantom"])
        track = np.asarray(tr.get("tip_track", ()))
        tips = track if len(track) else np.asarray(tr["tips"])  # the tip at 90 Hz when recorded, else after each action
        ax.plot(tips[:, 0], tips[:, 1], color="tab:blue", lw=1.0, label="tip trajectory")
        ax.set_title(labels.get(cond, cond), fontsize=9)
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def plot_force_traces(traces: dict[str, dict], labels: dict[str, str], path: str | Path, title: str = "") -> Path:
    """Operating force (N) against robot time per condition; the decisions where the force mode was
    recognised abnormal (the avoiding manoeuvre starts) are marked."""
    fig, axes = plt.subplots(len(traces), 1, figsize=(9, 2.4 * len(traces)), squeeze=False, sharex=True)
    for ax, (cond, tr) in zip(axes[:, 0], traces.items(), strict=True):
        f = np.asarray(tr["force"])
        t = np.arange(len(f)) / float(tr.get("sample_hz", 90.0))
        ax.plot(t, f, lw=0.7, color="tab:blue")
        ev = np.asarray(tr.get("events", ()), bool)[: len(f)]
        if ev.any():  # the physics events behind the abnormal label (tip blocked, buckling, plaque contact)
            ax.fill_between(t[: len(ev)], 0, 1, where=ev, transform=ax.get_xaxis_transform(), color="tab:orange", alpha=0.3,
                            label="physics event (abnormal mode)")
        dec, times = tr.get("decisions") or [], np.asarray(tr.get("decision_times", []))
        abn = [times[i] for i, (mode, _) in enumerate(dec) if mode == 1 and i < len(times)]
        if abn:
            at = np.clip((np.asarray(abn) * float(tr.get("sample_hz", 90.0))).astype(int), 0, max(len(f) - 1, 0))
            ax.plot(abn, f[at] if len(f) else np.zeros(len(abn)), "rv", ms=6, label="recognised abnormal -> avoid")
        if ev.any() or abn:
            ax.legend(fontsize=7, loc="upper left")
        ax.set_ylabel("force (N)")
        ax.set_title(labels.get(cond, cond), fontsize=9)
    axes[-1, 0].set_xlabel("robot time (s)")
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path)


def plot_operating_times(rows: pd.DataFrame, conditions: list[str], label: Callable[[str], str], path: str | Path,
                         time_limit_s: float = 100.0) -> Path:
    """Histogram of the operating times of the successful episodes per condition, with SR (its Wilson
    95 % interval) and AOT."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    bins = np.linspace(0, time_limit_s, 21)
    for c in conditions:
        r = rows[rows.condition == c]
        ok = r[r.success.astype(bool)]
        aot = ok.time_s.mean() if len(ok) else float("nan")
        ax.hist(ok.time_s, bins=bins, histtype="step", lw=1.4, label=f"{label(c)}: SR {rate_with_interval(len(ok), len(r))}, AOT {aot:.1f} s")
    ax.set_xlabel("operating time (s, robot time)")
    ax.set_ylabel("successful episodes")
    ax.set_title("Case III (obstacle and branch passing): distribution of operating times", fontsize=9)
    ax.legend(fontsize=7)
    return save_figure(fig, path)
