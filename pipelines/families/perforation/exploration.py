"""The perforation paper's haptic exploration study (Sec. III-D), simulated: subjects compare the
stiffness of two films of the same stiffness with a 200 ms image delay, once with conventional
constant force feedback and once with the risk detector in the loop; Table II counts the subjects
who perforated a film.

Each subject is drawn from ``SubjectPopulation`` (intended-force ceilings around the median f_p, so
conventional feedback does not guarantee a perforation) and sees the same film (both films of the
pair have identical properties) and the same random stream under both systems (common random
numbers), so the systems differ only in the controller. The films come from a batch the detector
never saw: drawn from the study's own seed stream (never a demonstration's), optionally with the
batch's own population (``exploration.film_batch`` overrides ``dataset.simulate.film``). Seeds are
written with the results. The study runs on the closed-loop harness (``pipelines.closed_loop``):
one episode = one session of (system, subject).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError
from core.files import atomic_write_text
from datasets.perforation.physics import FilmPopulation
from datasets.perforation.simulator import BenchParams, ExplorationSubject, SubjectPopulation, run_session
from datasets.seeding import indexed_seed
from pipelines.closed_loop import ClosedLoopStudy, Episode, EpisodeKey, Traces, file_digest, require_checkpoint, run_episodes, run_study
from pipelines.families.perforation.online_detector import OnlineRiskDetector
from pipelines.families.perforation.plots import plot_exploration_session
from pipelines.families.perforation.safety_controller import SafetyController
from pipelines.tables import write_table

log = logging.getLogger(__name__)

SYSTEMS = ("conventional", "detector", "rule")
SYSTEM_NAMES = {"conventional": "Conventional force feedback system", "detector": "The proposed system",
                "rule": "Force-ratio rule in the loop (baseline)"}


def subject_seed(base_seed: int, index: int) -> int:
    """Seed of the subject at ``index`` (0-based) of the study's list: its film and its random stream."""
    return indexed_seed(base_seed, (104_729, index + 1))


class ExplorationStudy(ClosedLoopStudy):
    """Subjects x systems (conventional, detector, and with a ``baseline`` detector the force-ratio
    rule driving the same safety controller), one session each; the record of a session is its
    outcome (perforated, at which press), forces (N, and over f_p), duration and stops."""

    kind = "exploration"
    conditions = SYSTEMS[:2]

    def __init__(self, detector: OnlineRiskDetector, subjects: list[str], n_presses: int, seed: int, bench: BenchParams | None = None,
                 population: FilmPopulation | None = None, latch_withdraw_mm: float | None = 1.0, checkpoint: str | Path | None = None,
                 footnote: str = "", params: dict[str, Any] | None = None, subject_population: SubjectPopulation | None = None,
                 baseline: OnlineRiskDetector | None = None, baseline_checkpoint: str | Path | None = None) -> None:
        if len(set(subjects)) != len(subjects) or not subjects:
            raise ConfigError(f"subjects must be distinct names, got {list(subjects)}")
        self.subject_population = subject_population or SubjectPopulation()
        self.baseline, self.baseline_checkpoint = baseline, baseline_checkpoint
        self.conditions = SYSTEMS if baseline is not None else SYSTEMS[:2]
        self.detector, self.subjects, self.n_presses, self.base_seed = detector, list(subjects), int(n_presses), int(seed)
        self.bench, self.population = bench or BenchParams(), population or FilmPopulation()
        self.latch_withdraw_mm, self.checkpoint, self.footnote, self._params = latch_withdraw_mm, checkpoint, footnote, params or {}

    # -- episodes ------------------------------------------------------------------------------
    def seed(self, subject: str, rep: int) -> int:
        return subject_seed(self.base_seed, self.subjects.index(subject))

    def policy(self, condition: str) -> OnlineRiskDetector | None:
        return {"detector": self.detector, "rule": self.baseline}.get(condition)

    def episode(self, key: EpisodeKey, policy: OnlineRiskDetector | None) -> Episode:
        film = self.population.draw(np.random.default_rng(key.seed))
        rng = np.random.default_rng(key.seed + 1)
        profile = self.subject_population.draw(key.subject, np.random.default_rng(key.seed + 2))
        subject = ExplorationSubject(profile, rng, self.n_presses, image_delay_s=self.bench.image_delay_s)
        controller = None
        if policy is not None:
            controller = SafetyController(policy, self.latch_withdraw_mm)
            controller.reset()
        res = run_session(subject, film, rng, self.bench, controller)
        f_p = film.static_force(film.x_perforation_mm)
        record = session_record(key, subject, res, f_p, self.bench.sample_rate_hz)
        record.update({"max_press_N": profile.max_press_N, "max_press_over_f_p": profile.max_press_N / f_p, "visual_depth_mm": profile.visual_depth_mm,
                       "x_perforation_mm": film.x_perforation_mm})
        return Episode(record, (res, f_p))

    def keep_trace(self, key: EpisodeKey) -> bool:
        return True  # a session's arrays are small; the plotted subject is known only at the end

    def fingerprint(self) -> str | None:
        if self.checkpoint is None:
            return None
        return file_digest(self.checkpoint) + ("" if self.baseline_checkpoint is None else "+" + file_digest(self.baseline_checkpoint))

    # -- reports -------------------------------------------------------------------------------
    def tables(self, frame: pd.DataFrame, out_dir: Path) -> dict[str, pd.DataFrame]:
        t2 = table2(frame)
        write_table(t2, out_dir / "table2_user_experiment", title="Table II: results of the (simulated) user experiment", footnote=self.footnote)
        atomic_write_text(out_dir / "exploration_sessions.csv", frame.to_csv(index=False))
        return {"table2_user_experiment": t2}

    def plots(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame], traces: Traces, out_dir: Path) -> list[Path]:
        """Fig. 10 style sessions of the first subject who perforated with conventional feedback (else the first)."""
        show = next((s for s in self.subjects if frame[(frame.system == "conventional") & (frame.subject == s)]["perforated"].any()), self.subjects[0])
        paths = []
        for system in self.conditions:
            res, f_p = traces(system, show)
            a = res.arrays
            paths.append(plot_exploration_session(a["time"], a["force"], f_p, res.levels, a["depth"], out_dir / f"session_{system}_{show}.png",
                                                  title=f"{SYSTEM_NAMES[system]}: subject {show}"))
        return paths

    def summary(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame]) -> dict[str, float]:
        summary = {f"perforated_subjects.{s}": float(frame[frame.system == s]["perforated"].sum()) for s in self.conditions}
        summary.update({f"peak_over_f_p.{s}": float(frame[frame.system == s]["peak_over_f_p"].mean()) for s in self.conditions})
        summary["n_subjects"] = float(len(self.subjects))
        return summary

    def condition_metrics(self, condition: str, rows: pd.DataFrame) -> dict[str, float]:
        m = {f"perforated.{r.subject}": float(r.perforated) for r in rows.itertuples()}
        m.update({f"peak_over_f_p.{r.subject}": r.peak_over_f_p for r in rows.itertuples()})
        m["perforated_subjects"] = float(rows["perforated"].sum())
        return m

    def params(self) -> dict[str, Any]:
        return self._params


def session_record(key: EpisodeKey, subject: ExplorationSubject, res: Any, f_p: float, sample_rate_hz: float) -> dict[str, Any]:
    """One row of ``exploration_sessions.csv`` from a finished session (forces in N, times in s)."""
    a = res.arrays
    stops = pd.Series([p["stop"] for p in subject.press_log]).value_counts().to_dict()
    return {
        "system": key.condition, "subject": key.subject, "seed": key.seed, "perforated": subject.perforated_press is not None,
        "perforated_at_press": -1 if subject.perforated_press is None else subject.perforated_press + 1,
        "presses": subject.press + (1 if subject.perforated_press is not None else 0), "f_p_N": f_p,
        "peak_force_N": float(a["force_true"].max()), "peak_over_f_p": float(a["force_true"].max() / f_p),
        "duration_s": float(a["time"][-1]), "stops_by_force": stops.get("force", 0), "stops_by_image": stops.get("image", 0),
        "stops_by_motion_stop": stops.get("stopped", 0),
        "time_level2_s": float((res.levels == 2).sum() / sample_rate_hz) if res.levels is not None else 0.0,
    }


def run_exploration(detector: OnlineRiskDetector, subjects: list[str], n_presses: int, seed: int,
                    bench: BenchParams | None = None, population: FilmPopulation | None = None,
                    latch_withdraw_mm: float | None = 1.0, subject_population: SubjectPopulation | None = None) -> tuple[pd.DataFrame, dict]:
    """One session per subject and system, in memory (no files, no mlflow); returns per-session rows
    and the recorded sessions {(system, subject): (session result, f_p N)}."""
    study = ExplorationStudy(detector, subjects, n_presses, seed, bench, population, latch_withdraw_mm, subject_population=subject_population)
    episodes = run_episodes(study, progress=False)
    sessions = {(k.condition, k.subject): episodes.traces(k.condition, k.subject, k.rep) for k in episodes.keys}
    return episodes.frame(), sessions


def table2(frame: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table II: subjects who perforated a film, per system present in ``frame``."""
    out = []
    for system in [s for s in SYSTEMS if (frame["system"] == s).any()]:
        f = frame[frame["system"] == system]
        out.append({"System": SYSTEM_NAMES[system], "Number of perforation": f"{int(f['perforated'].sum())}/{len(f)}",
                    "presses before the end": int(f["presses"].sum()), "mean peak force / f_p": round(float(f["peak_over_f_p"].mean()), 3)})
    return pd.DataFrame(out)


def study_populations(cfg: DictConfig) -> tuple[FilmPopulation, SubjectPopulation]:
    """The study's film batch (``dataset.simulate.film`` with ``exploration.film_batch`` on top) and
    subject population (``exploration.subject_population``)."""
    ec = cfg.exploration
    def plain(node: Any) -> dict[str, Any]:
        return OmegaConf.to_container(node, resolve=True) if node is not None else {}

    film = {**plain(cfg.dataset.simulate.film), **plain(ec.get("film_batch"))}
    subjects = {k: tuple(v) if isinstance(v, list) else v for k, v in plain(ec.get("subject_population")).items()}
    return FilmPopulation(**film), SubjectPopulation(**subjects)


def exploration_study(cfg: DictConfig) -> dict[str, float]:
    """Run the study (``cfg.exploration``) with the configured detector checkpoint; write Table II and plots; log to mlflow."""
    ec = cfg.exploration
    ckpt = require_checkpoint(ec.checkpoint, "detector checkpoint")
    detector = OnlineRiskDetector.from_checkpoint(ckpt)
    base_ckpt = require_checkpoint(ec.baseline_checkpoint, "force-ratio rule checkpoint") if ec.get("baseline_checkpoint") else None
    baseline = OnlineRiskDetector.from_checkpoint(base_ckpt) if base_ckpt is not None else None
    bench = replace(BenchParams(), image_delay_s=float(ec.image_delay_ms) / 1000.0, sample_rate_hz=float(detector.front_end.params.sample_rate_hz))
    population, subject_population = study_populations(cfg)
    latch = None if ec.latch_withdraw_mm is None else float(ec.latch_withdraw_mm)
    footnote = (f"{len(ec.subjects)} simulated subjects (intended-force ceiling log-normal, median {subject_population.max_press_median_N} N, "
                f"log SD {subject_population.max_press_log_sd}; films of a batch the detector never saw), {ec.presses} presses each at most, "
                f"image delay {ec.image_delay_ms} ms; detector {ckpt}"
                + (f"; baseline: the force-ratio rule {base_ckpt} (same fold, same safety controller)" if base_ckpt else "")
                + "; subjects' ceilings over their film's f_p and seeds in exploration_sessions.csv.")
    study = ExplorationStudy(detector, list(ec.subjects), int(ec.presses), int(ec.seed), bench, population, latch, checkpoint=ckpt, footnote=footnote,
                             params={"exploration": OmegaConf.to_container(cfg, resolve=True)["exploration"]}, subject_population=subject_population,
                             baseline=baseline, baseline_checkpoint=base_ckpt)
    summary = run_study(study, cfg).summary
    log.info("exploration: perforated subjects %s (of %d)", {s: summary[f"perforated_subjects.{s}"] for s in study.conditions}, len(ec.subjects))
    return summary
