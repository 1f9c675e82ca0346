"""The perforation paper's haptic exploration study (Sec. III-D), simulated: subjects compare the
stiffness of two films of the same stiffness with a 200 ms image delay, once with conventional
constant force feedback and once with the risk detector in the loop; Table II counts the subjects
who perforated a film.

Each subject sees the same film (both films of the pair have identical properties) and the same
random stream under both systems (common random numbers), so the systems differ only in the
controller. Seeds are written with the results. The study runs on the closed-loop harness
(``pipelines.closed_loop``): one episode = one session of (system, subject).
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from datasets.perforation.physics import FilmPopulation
from datasets.perforation.simulator import SUBJECTS, BenchParams, ExplorationSubject, run_session
from datasets.seeding import indexed_seed
from datasets.store.writer import atomic_write_text
from pipelines.closed_loop import ClosedLoopStudy, Episode, EpisodeKey, Traces, file_digest, require_checkpoint, run_episodes, run_study
from pipelines.families.perforation.online_detector import OnlineRiskDetector
from pipelines.families.perforation.plots import plot_exploration_session
from pipelines.families.perforation.safety_controller import SafetyController
from pipelines.tables import write_table

log = logging.getLogger(__name__)

SYSTEMS = ("conventional", "detector")
SYSTEM_NAMES = {"conventional": "Conventional force feedback system", "detector": "The proposed system"}


def subject_seed(base_seed: int, index: int) -> int:
    """Seed of the subject at ``index`` (0-based) of the study's list: its film and its random stream."""
    return indexed_seed(base_seed, (104_729, index + 1))


class ExplorationStudy(ClosedLoopStudy):
    """Subjects x systems (conventional, detector), one session each; the record of a session is its
    outcome (perforated, at which press), forces (N, and over f_p), duration and stops."""

    kind = "exploration"
    conditions = SYSTEMS

    def __init__(self, detector: OnlineRiskDetector, subjects: list[str], n_presses: int, seed: int, bench: BenchParams | None = None,
                 population: FilmPopulation | None = None, latch_withdraw_mm: float | None = 1.0, checkpoint: str | Path | None = None,
                 footnote: str = "", params: dict[str, Any] | None = None) -> None:
        unknown = [s for s in subjects if s not in SUBJECTS]
        if unknown:
            raise KeyError(f"unknown subject '{unknown[0]}'; valid: {sorted(SUBJECTS)}")
        self.detector, self.subjects, self.n_presses, self.base_seed = detector, list(subjects), int(n_presses), int(seed)
        self.bench, self.population = bench or BenchParams(), population or FilmPopulation()
        self.latch_withdraw_mm, self.checkpoint, self.footnote, self._params = latch_withdraw_mm, checkpoint, footnote, params or {}

    # -- episodes ------------------------------------------------------------------------------
    def seed(self, subject: str, rep: int) -> int:
        return subject_seed(self.base_seed, self.subjects.index(subject))

    def policy(self, condition: str) -> OnlineRiskDetector | None:
        return self.detector if condition == "detector" else None

    def episode(self, key: EpisodeKey, policy: OnlineRiskDetector | None) -> Episode:
        film = self.population.draw(np.random.default_rng(key.seed))
        rng = np.random.default_rng(key.seed + 1)
        subject = ExplorationSubject(SUBJECTS[key.subject], rng, self.n_presses, image_delay_s=self.bench.image_delay_s)
        controller = None
        if policy is not None:
            controller = SafetyController(policy, self.latch_withdraw_mm)
            controller.reset()
        res = run_session(subject, film, rng, self.bench, controller)
        f_p = film.static_force(film.x_perforation_mm)
        return Episode(session_record(key, subject, res, f_p, self.bench.sample_rate_hz), (res, f_p))

    def keep_trace(self, key: EpisodeKey) -> bool:
        return True  # a session's arrays are small; the plotted subject is known only at the end

    def fingerprint(self) -> str | None:
        return None if self.checkpoint is None else file_digest(self.checkpoint)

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
        for system in SYSTEMS:
            res, f_p = traces(system, show)
            a = res.arrays
            paths.append(plot_exploration_session(a["time"], a["force"], f_p, res.levels, a["depth"], out_dir / f"session_{system}_{show}.png",
                                                  title=f"{SYSTEM_NAMES[system]}: subject {show}"))
        return paths

    def summary(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame]) -> dict[str, float]:
        summary = {f"perforated_subjects.{s}": float(frame[frame.system == s]["perforated"].sum()) for s in SYSTEMS}
        summary.update({f"peak_over_f_p.{s}": float(frame[frame.system == s]["peak_over_f_p"].mean()) for s in SYSTEMS})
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
                    latch_withdraw_mm: float | None = 1.0) -> tuple[pd.DataFrame, dict]:
    """One session per subject and system, in memory (no files, no mlflow); returns per-session rows
    and the recorded sessions {(system, subject): (session result, f_p N)}."""
    study = ExplorationStudy(detector, subjects, n_presses, seed, bench, population, latch_withdraw_mm)
    episodes = run_episodes(study, progress=False)
    sessions = {(k.condition, k.subject): episodes.traces(k.condition, k.subject, k.rep) for k in episodes.keys}
    return episodes.frame(), sessions


def table2(frame: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table II: subjects who perforated a film, per system."""
    out = []
    for system in SYSTEMS:
        f = frame[frame["system"] == system]
        out.append({"System": SYSTEM_NAMES[system], "Number of perforation": f"{int(f['perforated'].sum())}/{len(f)}",
                    "presses before the end": int(f["presses"].sum()), "mean peak force / f_p": round(float(f["peak_over_f_p"].mean()), 3)})
    return pd.DataFrame(out)


def exploration_study(cfg: DictConfig) -> dict[str, float]:
    """Run the study (``cfg.exploration``) with the configured detector checkpoint; write Table II and plots; log to mlflow."""
    ec = cfg.exploration
    ckpt = require_checkpoint(ec.checkpoint, "detector checkpoint")
    detector = OnlineRiskDetector.from_checkpoint(ckpt)
    bench = replace(BenchParams(), image_delay_s=float(ec.image_delay_ms) / 1000.0, sample_rate_hz=float(detector.front_end.params.sample_rate_hz))
    population = FilmPopulation(**OmegaConf.to_container(cfg.dataset.simulate.film, resolve=True))
    latch = None if ec.latch_withdraw_mm is None else float(ec.latch_withdraw_mm)
    footnote = (f"{len(ec.subjects)} simulated subjects, {ec.presses} presses each at most, image delay {ec.image_delay_ms} ms; "
                f"detector {ckpt}; seeds in exploration_sessions.csv.")
    study = ExplorationStudy(detector, list(ec.subjects), int(ec.presses), int(ec.seed), bench, population, latch, checkpoint=ckpt, footnote=footnote,
                             params={"exploration": OmegaConf.to_container(cfg, resolve=True)["exploration"]})
    summary = run_study(study, cfg).summary
    log.info("exploration: perforated subjects conventional %d/%d, detector %d/%d", summary["perforated_subjects.conventional"],
             len(ec.subjects), summary["perforated_subjects.detector"], len(ec.subjects))
    return summary
