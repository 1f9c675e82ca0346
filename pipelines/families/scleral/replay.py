"""Closed-loop replay of the scleral validation study (the paper's Section III-B, Tables I-III).

Simulated users perform vessel-following trials while a warning sounds from: nothing (C0), the
instantaneous threshold (C1), an instantaneous threshold at the lower level whose alarm rate on the
validation recordings of the predictor's fold matches the predictor's (C1m, matched to ``replay.matched``), the LSTM
predictor 250 ms ahead (C2), 500 ms ahead (C3). The user hears a warning after the reaction time and
slows down, backs off and re-centres the pivot; every heeded alarm costs task time and alarms the
user judged false lower the probability of heeding the next (``AlarmResponse`` of
``datasets.scleral.simulator``, parameters in ``replay.response``). So C1m against its predictor
separates prediction from alarm frequency. Every condition's events are scored on the one common
look-back (``dataset.events.lookback_ms``). The conditions of one repetition share the trial seed (the same
vessel, noise and behaviour draws), so they differ only by the feedback. The study runs on the
closed-loop harness (``pipelines.closed_loop``): one episode = one trial of (condition, user, rep).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError, UnknownNameError
from core.files import atomic_write_text
from datasets.scleral.datamodule import WarningTaskSpec, refuse_oracle
from datasets.scleral.fbg import FBGCalibration, calibration_validation
from datasets.scleral.generate import trial_seed
from datasets.scleral.labels import force_magnitude
from datasets.scleral.rates import ms_to_samples, same_rate
from datasets.scleral.simulator import USERS, AlarmResponse, Behaviour, EyePhysics, VesselFollowingTrial, behaviour_from_config
from datasets.store.reader import open_store
from models.checkpoint_io import load_lightning
from models.scleral.streaming import StreamingWarningPredictor
from models.scleral.warning_module import WarningModule
from pipelines.closed_loop import ClosedLoopStudy, Episode, EpisodeKey, Traces, file_digest, require_checkpoint, run_study
from pipelines.families.scleral.matching import checkpoint_validation_ids, match_alarm_rate
from pipelines.families.scleral.plots import plot_calibration, plot_warning_timeline
from pipelines.metrics.warning import event_counts, unsafe_events
from pipelines.plots import plot_grouped_bars
from pipelines.tables import mean_sd, write_table

log = logging.getLogger(__name__)

CONDITIONS = ("C0", "C1", "C1m", "C2", "C3")
PREDICTOR_CONDITIONS = ("C2", "C3")


class RecordingWarning:
    """Wraps a warning source; remembers the status it gave after each sample."""

    def __init__(self, source: Callable[[np.ndarray], bool] | None) -> None:
        self.source = source
        self.trace: list[bool] = []

    def __call__(self, force: np.ndarray) -> bool:
        w = bool(self.source(force)) if self.source is not None else False
        self.trace.append(w)
        return w


def load_predictor(ckpt: str | Path, emit_rate_hz: float | None = None, stream_rate_hz: float | None = None
                   ) -> tuple[StreamingWarningPredictor, WarningTaskSpec]:
    """Streaming predictor of a trained checkpoint, at the checkpoint's evaluation rate by default.
    ``stream_rate_hz``: the rate (Hz) of the samples it will be fed; a checkpoint trained at another
    rate is refused (its windows and horizon are counted in samples)."""
    module = load_lightning(WarningModule, ckpt)
    spec = WarningTaskSpec.from_dict(module.hparams.task)
    refuse_oracle(spec, ckpt, "stream in the closed loop")
    if stream_rate_hz is not None and not same_rate(spec.sample_rate_hz, stream_rate_hz):
        raise ConfigError(f"checkpoint {ckpt} was trained on a {spec.sample_rate_hz:g} Hz stream, the replay's simulated tool samples at "
                         f"{float(stream_rate_hz):g} Hz: replay a checkpoint trained at {float(stream_rate_hz):g} Hz")
    emit = spec.eval_step if emit_rate_hz is None else max(1, int(round(spec.sample_rate_hz / emit_rate_hz)))
    return StreamingWarningPredictor(module, spec.history.history, spec.history.stride, emit), spec


@dataclass(frozen=True)
class MergedAlarms:
    """Alarms of one trial as the alarm-cost table counts them: warning runs closer than the merge
    gap are one alarm (as in the rate matching); an alarm is false when no unsafe sample lies within
    it or the look-back after its end."""

    n_alarms: int
    n_false: int


def merged_alarms(magnitude: np.ndarray, warning: np.ndarray, threshold_mN: float, lookback: int, merge_gap: int) -> MergedAlarms:
    """``magnitude`` (T,) mN and ``warning`` (T,) bool of one trial; ``lookback`` and ``merge_gap`` in
    samples. The false ones among the merged alarms, so that false <= alarms."""
    alarms = unsafe_events(np.asarray(warning, float), 0.5, merge_gap)
    unsafe = np.asarray(magnitude, float) > threshold_mN
    csum = np.concatenate([[0], np.cumsum(unsafe)])
    false = sum(int(csum[min(len(unsafe), e + lookback)] - csum[s] == 0) for s, e in alarms)
    return MergedAlarms(len(alarms), false)


@dataclass
class WarningPolicy:
    """A condition's warning source: none (C0), a threshold on |F| (C1, C1m) or a predictor (C2, C3)."""

    threshold_mN: float | None = None
    predictor: StreamingWarningPredictor | None = None

    def source(self) -> Callable[[np.ndarray], bool] | None:
        """The warning function of a new trial (the predictor is reset); None: no warning (C0)."""
        if self.predictor is not None:
            self.predictor.reset()
            return self.predictor.update
        if self.threshold_mN is not None:
            thr = self.threshold_mN
            return lambda f: float(np.hypot(f[0], f[1])) > thr
        return None


@dataclass
class ReplayTrace:
    """One trial's force magnitude (mN) and warning status per sample, shape (n,), at ``fs`` Hz."""

    magnitude: np.ndarray
    warning: np.ndarray
    fs: float


class ReplayStudy(ClosedLoopStudy):
    """Users x repetitions x conditions C0-C3; the record of a trial is its alpha, events, predictions,
    warning times, false alarms and duration."""

    kind = "replay"
    conditions = CONDITIONS
    headline_metrics = ("alpha.*", "beta.*", "beta_react.*", "alpha_order_users_ok", "calibration_rmse_mN")

    def __init__(self, users: list[str], reps: int, checkpoints: dict[str, str], threshold_mN: float, lookback_ms: float,
                 merge_gap_ms: float, reaction_ms: float, seed: int = 100, calibration: FBGCalibration | None = None,
                 params: dict[str, Any] | None = None, response: AlarmResponse | None = None,
                 matched_levels_mN: dict[str, float] | None = None, matched_on: dict[str, str] | None = None,
                 behaviour: Behaviour | None = None) -> None:
        """``matched_levels_mN``: condition -> level (mN) of the rate-matched thresholds; ``matched_on``:
        condition -> the recordings its rate was matched on (for the footnotes); ``behaviour``: how the
        users' misoperations arise (the data set's, default the ``paper`` preset)."""
        unknown = [u for u in users if u not in USERS]
        if unknown:
            raise UnknownNameError(f"unknown users {unknown}; valid: {sorted(USERS)}")
        missing = [c for c in PREDICTOR_CONDITIONS if c not in checkpoints]
        if missing:
            raise UnknownNameError(f"replay.checkpoints has no checkpoint for {missing}")
        for cond, path in checkpoints.items():
            require_checkpoint(path, f"checkpoint of {cond}")
        self.subjects, self.reps = list(users), int(reps)
        self.checkpoints = dict(checkpoints)
        self.threshold_mN, self.lookback_ms, self.merge_gap_ms = float(threshold_mN), float(lookback_ms), float(merge_gap_ms)
        self.reaction_ms = float(reaction_ms)
        self.base_seed = int(seed)
        self.calibration_model = calibration
        self.response = response or AlarmResponse()
        self.matched_levels_mN = dict(matched_levels_mN or {})
        self.matched_on = dict(matched_on or {})
        self.conditions = tuple(c for c in CONDITIONS if c != "C1m" or "C1m" in self.matched_levels_mN)
        self._params = params or {}
        self.behaviour = behaviour

    # -- episodes ------------------------------------------------------------------------------
    def seed(self, subject: str, rep: int) -> int:
        return trial_seed(self.base_seed, subject, rep, "R")

    def policy(self, condition: str) -> WarningPolicy:
        if condition == "C0":
            return WarningPolicy()
        if condition == "C1":
            return WarningPolicy(threshold_mN=self.threshold_mN)
        if condition in self.matched_levels_mN:
            return WarningPolicy(threshold_mN=self.matched_levels_mN[condition])
        return WarningPolicy(predictor=load_predictor(self.checkpoints[condition], stream_rate_hz=EyePhysics().sample_rate_hz)[0])

    def episode(self, key: EpisodeKey, policy: WarningPolicy) -> Episode:
        rec_warn = RecordingWarning(policy.source())
        trial = VesselFollowingTrial(USERS[key.subject], key.seed, response=self.response, behaviour=self.behaviour)
        warning = False
        while not trial.done:
            warning = rec_warn(trial.step(warning))
        rec = trial.record()
        mag = force_magnitude(rec["force"])
        warn = np.array(rec_warn.trace, dtype=bool)
        fs = 1.0 / float(np.median(np.diff(rec["time"])))
        counts = event_counts(mag, warn, fs, self.threshold_mN, ms_to_samples(self.lookback_ms, fs), ms_to_samples(self.merge_gap_ms, fs),
                              ms_to_samples(self.reaction_ms, fs))
        s = counts.summary()
        alarms = merged_alarms(mag, warn, self.threshold_mN, ms_to_samples(self.lookback_ms, fs), ms_to_samples(self.merge_gap_ms, fs))
        record = {
            "user": key.subject, "rep": key.rep, "condition": key.condition, "alpha": s["alpha"], "n_events": counts.n_events,
            "n_predicted": counts.n_predicted, "n_react": counts.n_react, "warning_times_s": list(counts.warning_times_s),
            "false_alarms_per_min": alarms.n_false / (len(mag) / fs / 60.0), "n_false_alarms": alarms.n_false,
            "n_warning_runs_false": counts.n_false_alarms, "n_alarms": alarms.n_alarms, "n_onsets": trial.alarms_heard,
            "n_heeded": trial.alarms_heeded, "n_judged": len(trial.judge.judged), "n_judged_false": trial.alarms_judged_false,
            "duration_s": len(mag) / fs,
        }
        return Episode(record, ReplayTrace(mag, warn, fs))

    def keep_trace(self, key: EpisodeKey) -> bool:
        return key.subject == self.subjects[0] and key.rep == 0

    def fingerprint(self) -> dict[str, str]:
        return {c: file_digest(p) for c, p in sorted(self.checkpoints.items())}

    # -- reports -------------------------------------------------------------------------------
    @cached_property
    def calibration(self) -> dict[str, Any] | None:
        """FBG calibration validation (the paper's Fig. 6), when the study has a calibration."""
        return None if self.calibration_model is None else calibration_validation(self.calibration_model, seed=self.base_seed)

    def tables(self, frame: pd.DataFrame, out_dir: Path) -> dict[str, pd.DataFrame]:
        tables = replay_tables(frame, out_dir, self.matched_levels_mN, self.threshold_mN, self.matched_on)
        atomic_write_text(out_dir / "replay_trials.csv", frame.drop(columns=["warning_times_s"]).to_csv(index=False))
        return tables

    def plots(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame], traces: Traces, out_dir: Path) -> list[Path]:
        paths = replay_plots(traces, self.subjects[:1] if self.reps else [], tables, out_dir, self.threshold_mN, self.merge_gap_ms, self.conditions)
        if self.calibration is not None:
            c = self.calibration
            paths.append(plot_calibration(c["applied_mN"], c["computed_mN"], c["rmse_mN"], out_dir / "fbg_calibration.png"))
        return paths

    def summary(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame]) -> dict[str, float]:
        ordering = alpha_ordering(frame)
        summary = {} if self.calibration is None else {"calibration_rmse_mN": self.calibration["rmse_mN"]}
        summary.update({"alpha_order_users_ok": float(sum(ordering.values())), "n_users": float(len(ordering))})
        summary.update({f"matched_level_mN.{c}": v for c, v in self.matched_levels_mN.items()})
        summary.update({f"matched_{k}.{c}": float(v[k]) for c, v in self._params.get("matched", {}).items()
                        for k in ("level_lo_mN", "level_hi_mN", "rate_se_per_min") if k in v})
        for cond in self.conditions:
            c = frame[frame["condition"] == cond]
            summary[f"alpha.{cond}"] = float(c["alpha"].mean())
            summary[f"duration_s.{cond}"] = float(c["duration_s"].mean())
            minutes = float(c["duration_s"].sum()) / 60.0
            summary[f"alarms_per_min.{cond}"] = float(c["n_alarms"].sum()) / minutes if minutes else float("nan")
            summary[f"false_alarms_per_min.{cond}"] = float(c["n_false_alarms"].sum()) / minutes if minutes else float("nan")
            if c["n_judged"].sum():
                summary[f"judged_false_share.{cond}"] = float(c["n_judged_false"].sum() / c["n_judged"].sum())
            if cond != "C0" and c["n_events"].sum():
                summary[f"beta.{cond}"] = float(c["n_predicted"].sum() / c["n_events"].sum())
                summary[f"beta_react.{cond}"] = float(c["n_react"].sum() / c["n_events"].sum())
                wt = np.concatenate([np.asarray(w, float) for w in c["warning_times_s"]])
                if len(wt):
                    summary[f"warning_time_mean_s.{cond}"] = float(wt.mean())
        return summary

    def condition_metrics(self, condition: str, rows: pd.DataFrame) -> dict[str, float]:
        by_user = rows.groupby("user")
        m = {f"alpha.{u}": float(g["alpha"].mean()) for u, g in by_user}
        m.update({f"n_events.{u}": float(g["n_events"].sum()) for u, g in by_user})
        m.update({f"n_predicted.{u}": float(g["n_predicted"].sum()) for u, g in by_user})
        m.update({f"n_react.{u}": float(g["n_react"].sum()) for u, g in by_user})
        m.update({f"duration_s.{u}": float(g["duration_s"].mean()) for u, g in by_user})
        m.update({f"n_alarms.{u}": float(g["n_alarms"].sum()) for u, g in by_user})
        m.update({f"n_false_alarms.{u}": float(g["n_false_alarms"].sum()) for u, g in by_user})
        return m

    def params(self) -> dict[str, Any]:
        return self._params


def replay_tables(frame: pd.DataFrame, out_dir: Path, matched_levels_mN: dict[str, float] | None = None, threshold_mN: float | None = None,
                  matched_on: dict[str, str] | None = None) -> dict[str, pd.DataFrame]:
    """Tables I (alpha %), II (beta, beta_react), III (early warning time), operating time and alarm
    costs (with each condition's share of alarms the simulated user judged false and the alarm level of
    the threshold conditions), per user and condition."""
    levels = {**({"C1": threshold_mN} if threshold_mN is not None else {}), **(matched_levels_mN or {})}
    users = sorted(frame["user"].unique())
    conds = [c for c in CONDITIONS if c in set(frame["condition"])]
    t1, t2, t3, t4 = [], [], [], []
    for user in users + ["all"]:
        sub = frame if user == "all" else frame[frame["user"] == user]
        row1, row2, row3, row4 = {"user": user}, {"user": user}, {"user": user}, {"user": user}
        for cond in conds:
            c = sub[sub["condition"] == cond]
            if c.empty:
                continue
            row1[cond] = round(100 * float(c["alpha"].mean()), 2)
            row4[cond] = mean_sd(float(c["duration_s"].mean()), float(c["duration_s"].std(ddof=1)) if len(c) > 1 else None, 1)
            if cond != "C0":
                n_ev, n_pr, n_re = int(c["n_events"].sum()), int(c["n_predicted"].sum()), int(c["n_react"].sum())
                row2[cond] = f"{n_pr / n_ev:.3f} ({n_pr}/{n_ev}); react {n_re / n_ev:.3f}" if n_ev else "-"
                wt = np.concatenate([np.asarray(w, float) for w in c["warning_times_s"]]) if len(c) else np.zeros(0)
                row3[cond] = mean_sd(float(wt.mean()), float(wt.std(ddof=1)) if len(wt) > 1 else None, 3) if len(wt) else "-"
        t1.append(row1), t2.append(row2), t3.append(row3), t4.append(row4)
    costs = []
    for cond in conds:
        c = frame[frame["condition"] == cond]
        minutes = float(c["duration_s"].sum()) / 60.0
        n_al = int(c["n_alarms"].sum())
        costs.append({
            "condition": cond, "alpha_%": round(100 * float(c["alpha"].mean()), 2), "alarms": n_al,
            "alarms_per_min": round(n_al / minutes, 2), "false_alarms": int(c["n_false_alarms"].sum()),
            "false_alarms_per_min": round(float(c["n_false_alarms"].sum()) / minutes, 2),
            "onsets": int(c["n_onsets"].sum()),
            "heeded_%": round(100 * float(c["n_heeded"].sum()) / float(c["n_onsets"].sum()), 1) if n_al else float("nan"),
            "judged_false": int(c["n_judged_false"].sum()),
            "judged_false_%": (round(100 * float(c["n_judged_false"].sum()) / float(c["n_judged"].sum()), 1)
                               if "n_judged" in c and c["n_judged"].sum() else float("nan")),
            "level_mN": round(float(levels[cond]), 1) if cond in levels else "-",
            "duration_s": mean_sd(float(c["duration_s"].mean()), float(c["duration_s"].std(ddof=1)) if len(c) > 1 else None, 1),
        })
    tables = {
        "table1_alpha": pd.DataFrame(t1),
        "table2_beta": pd.DataFrame(t2),
        "table3_warning_time": pd.DataFrame(t3),
        "operating_time": pd.DataFrame(t4),
        "alarm_costs": pd.DataFrame(costs),
    }
    matched = "; ".join(f"{c}: instantaneous at {v:.1f} mN, the level whose open-loop alarm rate on the "
                        f"{(matched_on or {}).get(c, 'held-out recordings')} matches the predictor's" for c, v in (matched_levels_mN or {}).items())
    conditions_note = "C0 none, C1 instantaneous at the unsafe threshold, " + (f"{matched}, " if matched else "") + "C2 LSTM 250 ms, C3 LSTM 500 ms ahead."
    notes = {
        "table1_alpha": f"Unsafe force time percentage alpha (%), mean over repetitions; {conditions_note}",
        "table2_beta": "Successful prediction rate beta = predicted / unsafe events: a warning strictly before the onset within the common "
                       "look-back (dataset.events.lookback_ms, every condition alike); react: share warned at lead >= the reaction time.",
        "table3_warning_time": "Early warning time (s), mean +- SD over predicted events (common look-back).",
        "operating_time": "Trial duration (s), mean +- SD: each heeded alarm costs the back-off and a pause (replay.response).",
        "alarm_costs": "Per condition over all trials: alarms (warning runs closer than the merge gap counted as one, as in the rate matching), false"
                       " alarms (those same alarms with no unsafe sample during them or within the look-back after them, so false <= alarms; in the "
                       "closed loop an alarm that made the user avert the event counts as false too), onsets (every rise of the warning: each is one "
                       "heed-or-ignore decision of the simulated user), share of onsets heeded (compliance falls with the alarms the user judged "
                       "false), alarms judged false and their share of the judged alarms (one rule for every condition: genuine when the seen force "
                       "reaches the unsafe level during or within replay.response.judge_window_s after the alarm, or was rising towards it when the "
                       "alarm was heard: slope projected replay.response.projection_s ahead >= the level; datasets/scleral/simulator.py AlarmJudge), "
                       "level_mN: the alarm level of the threshold conditions, trial duration. " + conditions_note,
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


def replay_plots(traces: Traces, users: list[str], tables: dict[str, pd.DataFrame], out_dir: Path, threshold_mN: float, merge_gap_ms: float,
                 conditions: tuple[str, ...] = CONDITIONS) -> list[Path]:
    """Alpha per user and condition (bars) and, for ``users``' repetition 0, each condition's warning
    timeline (Fig. 7 style) on the trial's own time axis (its sampling rate)."""
    t1 = tables["table1_alpha"]
    paths = [plot_grouped_bars(t1, "user", [c for c in conditions if c in t1], "alpha (%)", out_dir / "alpha_by_condition.png", "Unsafe time by condition")]
    for user in users:
        for cond in conditions:
            tr: ReplayTrace = traces(cond, user, 0)
            t = np.arange(len(tr.magnitude)) / tr.fs
            ev = unsafe_events(tr.magnitude, threshold_mN, ms_to_samples(merge_gap_ms, tr.fs))
            paths.append(plot_warning_timeline(t, tr.magnitude, tr.warning, threshold_mN, ev, out_dir / f"replay_{user}_{cond}.png", f"{user} rep 0, {cond}"))
    return paths


def replay_study(cfg: DictConfig) -> dict[str, float]:
    """Run the replay (``cfg.replay``), write Tables I-III (+ operating time, alarm costs, calibration
    report), log to mlflow. The matched conditions' levels are set on the validation recordings of
    their predictor checkpoint's fold (``matching.checkpoint_validation_ids``)."""
    rc = cfg.replay
    container = OmegaConf.to_container(cfg, resolve=True)
    ev = cfg.dataset.events
    matched: dict[str, float] = {}
    matched_on: dict[str, str] = {}
    rates: dict[str, dict[str, Any]] = {}
    if rc.get("matched"):
        store = open_store(cfg.dataset.store)
        grid = rc.match_levels_mN
        levels = list(np.arange(float(grid.start), float(grid.stop) + float(grid.step) / 2, float(grid.step)))
        for cond, source in rc.matched.items():
            ckpt = str(rc.checkpoints[source])
            ids, where = checkpoint_validation_ids(ckpt, rc.match_folds_dir, list(store.manifest["recording_id"]))
            m = match_alarm_rate(store, ids, ckpt, levels, float(ev.merge_gap_ms))
            matched[str(cond)] = m["level_mN"]
            matched_on[str(cond)] = (f"{where} ({m['predictor_alarms_per_min']:.1f} ± {m['rate_se_per_min']:.1f} alarms/min, Poisson SE; "
                                     f"every level from {m['level_lo_mN']:.1f} to {m['level_hi_mN']:.1f} mN alarms within one SE of it)")
            rates[str(cond)] = {**m, "matched_on": where, "recording_ids": ids}
            log.info("%s: level %.1f mN gives %.2f alarms/min on the %s, %s %.2f /min",
                     cond, m["level_mN"], m["threshold_alarms_per_min"], where, source, m["predictor_alarms_per_min"])
    study = ReplayStudy(
        list(rc.users), int(rc.reps), dict(rc.checkpoints), float(cfg.dataset.label.threshold_mN), float(ev.lookback_ms),
        float(ev.merge_gap_ms), float(ev.reaction_ms), seed=int(rc.seed), calibration=FBGCalibration.from_config(cfg.dataset.calibration),
        params={"replay": container["replay"], "dataset.label": container["dataset"]["label"], "dataset.events": container["dataset"]["events"],
                "dataset.simulate.behaviour": container["dataset"]["simulate"].get("behaviour"),
                "matched": rates},
        response=AlarmResponse(**container["replay"].get("response", {})), matched_levels_mN=matched, matched_on=matched_on,
        behaviour=behaviour_from_config(cfg.dataset.simulate.get("behaviour")),
    )
    summary = run_study(study, cfg).summary
    log.info("replay: alpha %s, ordering ok for %d/%d users",
             {c: round(summary[f"alpha.{c}"], 4) for c in study.conditions}, int(summary["alpha_order_users_ok"]), int(summary["n_users"]))
    return summary
