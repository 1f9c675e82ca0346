"""Closed-loop replay of the scleral validation study (the paper's Section III-B, Tables I-III).

Simulated users perform vessel-following trials while a warning sounds from: nothing (C0), the
instantaneous threshold (C1), the LSTM predictor 250 ms ahead (C2), 500 ms ahead (C3). The user
hears a warning after the reaction time and slows down, backs off and re-centres the pivot (see
``datasets.scleral.simulator``). The conditions of one repetition share the trial seed (the same
vessel, noise and behaviour draws), so they differ only by the feedback.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from datasets.scleral.datamodule import WarningTaskSpec, ms_to_samples
from datasets.scleral.generate import trial_seed
from datasets.scleral.labels import force_magnitude
from datasets.scleral.simulator import USERS, run_trial
from models.streaming import StreamingWarningPredictor
from models.warning_module import WarningModule
from pipelines.metrics.warning import EventCounts, event_counts, unsafe_events
from pipelines.plots import plot_grouped_bars, plot_warning_timeline
from pipelines.tables import mean_sd, write_table

CONDITIONS = ("C0", "C1", "C2", "C3")


class RecordingWarning:
    """Wraps a warning source; remembers the status it gave after each sample."""

    def __init__(self, source: Callable[[np.ndarray], bool] | None) -> None:
        self.source = source
        self.trace: list[bool] = []

    def __call__(self, force: np.ndarray) -> bool:
        w = bool(self.source(force)) if self.source is not None else False
        self.trace.append(w)
        return w


def load_predictor(ckpt: str | Path, emit_rate_hz: float | None = None) -> tuple[StreamingWarningPredictor, WarningTaskSpec]:
    """Streaming predictor of a trained checkpoint, at the checkpoint's evaluation rate by default."""
    module = WarningModule.load_from_checkpoint(str(ckpt), map_location="cpu")
    spec = WarningTaskSpec.from_dict(module.hparams.task)
    emit = spec.eval_step if emit_rate_hz is None else max(1, int(round(spec.sample_rate_hz / emit_rate_hz)))
    return StreamingWarningPredictor(module, spec.history.history, spec.history.stride, emit), spec


@dataclass
class ReplayResult:
    user: str
    rep: int
    condition: str
    counts: EventCounts
    duration_s: float
    magnitude: np.ndarray
    warning: np.ndarray


def run_replay(
    users: list[str],
    reps: int,
    checkpoints: dict[str, str],
    threshold_mN: float,
    horizons_ms: dict[str, float],
    merge_gap_ms: float,
    seed: int = 100,
    progress: bool = True,
) -> list[ReplayResult]:
    """Every user x repetition x condition; returns one result per trial."""
    loaded = {c: load_predictor(p) for c, p in checkpoints.items()}
    predictors = {c: pred for c, (pred, _) in loaded.items()}
    # a predictor's look-back interval is its own horizon; the config gives it for C1 only
    horizons_ms = {**horizons_ms, **{c: 1000.0 * spec.horizon / spec.sample_rate_hz for c, (_, spec) in loaded.items()}}
    results: list[ReplayResult] = []
    plan = [(u, r) for u in users for r in range(reps)]
    for user, rep in tqdm(plan, desc="closed-loop replay", disable=not progress):
        seed_ur = trial_seed(seed, user, rep, "R")
        for cond in CONDITIONS:
            if cond == "C0":
                source = None
            elif cond == "C1":
                source = lambda f: float(np.hypot(f[0], f[1])) > threshold_mN  # noqa: E731
            else:
                pred = predictors[cond]
                pred.reset()
                source = pred.update
            rec_warn = RecordingWarning(source)
            rec = run_trial(USERS[user], seed_ur, warning_fn=rec_warn)
            mag = force_magnitude(rec["force"])
            warn = np.array(rec_warn.trace, dtype=bool)
            fs = 1.0 / float(np.median(np.diff(rec["time"])))
            horizon = ms_to_samples(horizons_ms.get(cond, 0.0), fs)
            counts = event_counts(mag, warn, fs, threshold_mN, horizon, ms_to_samples(merge_gap_ms, fs))
            results.append(ReplayResult(user, rep, cond, counts, len(mag) / fs, mag, warn))
    return results


def replay_frame(results: list[ReplayResult]) -> pd.DataFrame:
    """One row per trial with its alpha, events, predictions, warning times, duration."""
    rows = []
    for r in results:
        s = r.counts.summary()
        rows.append(
            {
                "user": r.user,
                "rep": r.rep,
                "condition": r.condition,
                "alpha": s["alpha"],
                "n_events": r.counts.n_events,
                "n_predicted": r.counts.n_predicted,
                "warning_times_s": list(r.counts.warning_times_s),
                "false_alarms_per_min": s["false_alarms_per_min"],
                "duration_s": r.duration_s,
            }
        )
    return pd.DataFrame(rows)


def replay_tables(frame: pd.DataFrame, out_dir: Path) -> dict[str, pd.DataFrame]:
    """Tables I (alpha %), II (beta), III (early warning time) and operating time, per user and condition."""
    users = sorted(frame["user"].unique())
    t1, t2, t3, t4 = [], [], [], []
    for user in users + ["all"]:
        sub = frame if user == "all" else frame[frame["user"] == user]
        row1, row2, row3, row4 = {"user": user}, {"user": user}, {"user": user}, {"user": user}
        for cond in CONDITIONS:
            c = sub[sub["condition"] == cond]
            if c.empty:
                continue
            row1[cond] = round(100 * float(c["alpha"].mean()), 2)
            row4[cond] = mean_sd(float(c["duration_s"].mean()), float(c["duration_s"].std(ddof=1)) if len(c) > 1 else None, 1)
            if cond != "C0":
                n_ev, n_pr = int(c["n_events"].sum()), int(c["n_predicted"].sum())
                row2[cond] = f"{n_pr / n_ev:.3f} ({n_pr}/{n_ev})" if n_ev else "-"
                wt = np.concatenate([np.asarray(w, float) for w in c["warning_times_s"]]) if len(c) else np.zeros(0)
                row3[cond] = mean_sd(float(wt.mean()), float(wt.std(ddof=1)) if len(wt) > 1 else None, 3) if len(wt) else "-"
        t1.append(row1), t2.append(row2), t3.append(row3), t4.append(row4)
    tables = {
        "table1_alpha": pd.DataFrame(t1),
        "table2_beta": pd.DataFrame(t2),
        "table3_warning_time": pd.DataFrame(t3),
        "operating_time": pd.DataFrame(t4),
    }
    notes = {
        "table1_alpha": "Unsafe force time percentage alpha (%), mean over repetitions; C0 none, C1 instantaneous, C2 250 ms, C3 500 ms ahead.",
        "table2_beta": "Successful prediction rate beta = predicted / unsafe events (a warning within the horizon before onset; C1: at onset).",
        "table3_warning_time": "Early warning time (s), mean +- SD over predicted events.",
        "operating_time": "Trial duration (s), mean +- SD.",
    }
    for name, df in tables.items():
        write_table(df, out_dir / name, title=name.replace("_", " "), footnote=notes[name])
    return tables


def alpha_ordering(frame: pd.DataFrame) -> dict[str, bool]:
    """Per user: does mean alpha satisfy C3 <= C2 <= C1 <= C0?"""
    out = {}
    for user, sub in frame.groupby("user"):
        a = sub.groupby("condition")["alpha"].mean()
        out[user] = bool(a["C3"] <= a["C2"] <= a["C1"] <= a["C0"])
    return out


def replay_plots(
    results: list[ReplayResult], tables: dict[str, pd.DataFrame], out_dir: Path, threshold: float, merge_gap: int, fs: float = 200.0
) -> list[Path]:
    paths = []
    t1 = tables["table1_alpha"]
    paths.append(plot_grouped_bars(t1, "user", [c for c in CONDITIONS if c in t1], "alpha (%)", out_dir / "alpha_by_condition.png", "Unsafe time by condition"))
    first_user = results[0].user if results else None
    for r in results:
        if r.user == first_user and r.rep == 0:
            t = np.arange(len(r.magnitude)) / fs
            ev = unsafe_events(r.magnitude, threshold, merge_gap)
            paths.append(
                plot_warning_timeline(
                    t, r.magnitude, r.warning, threshold, ev, out_dir / f"replay_{r.user}_{r.condition}.png", f"{r.user} rep 0, {r.condition}"
                )
            )
    return paths
