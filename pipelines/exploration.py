"""The perforation paper's haptic exploration study (Sec. III-D), simulated: subjects compare the
stiffness of two films of the same stiffness with a 200 ms image delay, once with conventional
constant force feedback and once with the risk detector in the loop; Table II counts the subjects
who perforated a film.

Each subject sees the same film (both films of the pair have identical properties) and the same
random stream under both systems (common random numbers), so the systems differ only in the
controller. Seeds are written with the results.
"""

from __future__ import annotations

import json
import logging
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from datasets.perforation.physics import FilmPopulation
from datasets.perforation.simulator import SUBJECTS, BenchParams, ExplorationSubject, run_session
from datasets.store.writer import atomic_write_text
from models.online_risk_detector import OnlineRiskDetector
from pipelines.plots import plot_exploration_session
from pipelines.safety_controller import SafetyController
from pipelines.tables import write_table
from pipelines.tracking import KIND_TAG, Tracker, config_hash

log = logging.getLogger(__name__)

SYSTEMS = ("conventional", "detector")
SYSTEM_NAMES = {"conventional": "Conventional force feedback system", "detector": "The proposed system"}


def subject_seed(base_seed: int, index: int) -> int:
    return int(base_seed) * 1_000_003 + 104_729 * (index + 1)


def run_exploration(detector: OnlineRiskDetector, subjects: list[str], n_presses: int, seed: int,
                    bench: BenchParams | None = None, population: FilmPopulation | None = None,
                    latch_withdraw_mm: float | None = 1.0) -> tuple[pd.DataFrame, dict]:
    """One session per subject and system; returns per-session rows and the recorded sessions."""
    bench = bench or BenchParams()
    population = population or FilmPopulation()
    rows, sessions = [], {}
    for i, name in enumerate(subjects):
        if name not in SUBJECTS:
            raise KeyError(f"unknown subject '{name}'; valid: {sorted(SUBJECTS)}")
        s = subject_seed(seed, i)
        film = population.draw(np.random.default_rng(s))
        for system in SYSTEMS:
            rng = np.random.default_rng(s + 1)
            subject = ExplorationSubject(SUBJECTS[name], rng, n_presses, image_delay_s=bench.image_delay_s)
            controller = None
            if system == "detector":
                controller = SafetyController(detector, latch_withdraw_mm)
                controller.reset()
            res = run_session(subject, film, rng, bench, controller)
            a = res.arrays
            f_p = film.static_force(film.x_perforation_mm)
            stops = pd.Series([p["stop"] for p in subject.press_log]).value_counts().to_dict()
            rows.append({
                "system": system, "subject": name, "seed": s, "perforated": subject.perforated_press is not None,
                "perforated_at_press": -1 if subject.perforated_press is None else subject.perforated_press + 1,
                "presses": subject.press + (1 if subject.perforated_press is not None else 0), "f_p_N": f_p,
                "peak_force_N": float(a["force_true"].max()), "peak_over_f_p": float(a["force_true"].max() / f_p),
                "duration_s": float(a["time"][-1]), "stops_by_force": stops.get("force", 0), "stops_by_image": stops.get("image", 0),
                "stops_by_motion_stop": stops.get("stopped", 0),
                "time_level2_s": float((res.levels == 2).sum() / bench.sample_rate_hz) if res.levels is not None else 0.0,
            })
            sessions[(system, name)] = (res, f_p)
    return pd.DataFrame(rows), sessions


def table2(frame: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table II: subjects who perforated a film, per system."""
    out = []
    for system in SYSTEMS:
        f = frame[frame["system"] == system]
        out.append({"System": SYSTEM_NAMES[system], "Number of perforation": f"{int(f['perforated'].sum())}/{len(f)}",
                    "presses before the end": int(f["presses"].sum()), "mean peak force / f_p": round(float(f["peak_over_f_p"].mean()), 3)})
    return pd.DataFrame(out)


def exploration_study(cfg: DictConfig) -> dict[str, float]:
    """Run the study with the configured detector checkpoint; write Table II and plots; log to mlflow."""
    ec = cfg.exploration
    ckpt = Path(ec.checkpoint)
    if not ckpt.exists():
        raise FileNotFoundError(f"detector checkpoint {ckpt} not found; train it first: python train.py experiment=perforation_table1")
    detector = OnlineRiskDetector.from_checkpoint(ckpt)
    bench = replace(BenchParams(), image_delay_s=float(ec.image_delay_ms) / 1000.0, sample_rate_hz=float(detector.front_end.params.sample_rate_hz))
    population = FilmPopulation(**OmegaConf.to_container(cfg.dataset.simulate.film, resolve=True))
    latch = None if ec.latch_withdraw_mm is None else float(ec.latch_withdraw_mm)
    frame, sessions = run_exploration(detector, list(ec.subjects), int(ec.presses), int(ec.seed), bench, population, latch)
    out = Path(cfg.paths.report_dir)
    out.mkdir(parents=True, exist_ok=True)
    t2 = table2(frame)
    paths = write_table(t2, out / "table2_user_experiment", title="Table II: results of the (simulated) user experiment",
                        footnote=f"{len(ec.subjects)} simulated subjects, {ec.presses} presses each at most, image delay {ec.image_delay_ms} ms; "
                                 f"detector {ckpt}; seeds in exploration_sessions.csv.")
    atomic_write_text(out / "exploration_sessions.csv", frame.to_csv(index=False))
    paths.append(out / "exploration_sessions.csv")
    show = next((s for s in ec.subjects if frame[(frame.system == "conventional") & (frame.subject == s)]["perforated"].any()), ec.subjects[0])
    for system in SYSTEMS:
        res, f_p = sessions[(system, show)]
        a = res.arrays
        paths.append(plot_exploration_session(a["time"], a["force"], f_p, res.levels, a["depth"], out / f"session_{system}_{show}.png",
                                              title=f"{SYSTEM_NAMES[system]}: subject {show}"))
    summary = {f"perforated_subjects.{s}": float(frame[frame.system == s]["perforated"].sum()) for s in SYSTEMS}
    summary.update({f"peak_over_f_p.{s}": float(frame[frame.system == s]["peak_over_f_p"].mean()) for s in SYSTEMS})
    summary["n_subjects"] = float(len(ec.subjects))
    atomic_write_text(Path(cfg.paths.metrics_file), json.dumps(summary, indent=1, sort_keys=True))

    tracker = Tracker(cfg.tracking.uri, cfg.tracking.experiment, cfg.tracking.get("artifact_location"))
    container = OmegaConf.to_container(cfg, resolve=True)
    parent, _ = tracker.parent_run(cfg.name, config_hash(container), {"surgforce.family": "perforation", "surgforce.experiment": cfg.name},
                                   resume=False)
    tracker.set_tags(parent, {KIND_TAG: "exploration"})
    tracker.log_params(parent, {"exploration": container["exploration"]})
    for system in SYSTEMS:
        run = tracker.nested_run(parent, system)
        f = frame[frame.system == system]
        m = {f"perforated.{r.subject}": float(r.perforated) for r in f.itertuples()}
        m.update({f"peak_over_f_p.{r.subject}": r.peak_over_f_p for r in f.itertuples()})
        m["perforated_subjects"] = float(f["perforated"].sum())
        tracker.log_metrics(run, m)
        tracker.complete(run)
    tracker.log_metrics(parent, summary)
    tracker.log_artifacts(parent, paths)
    tracker.complete(parent)
    log.info("exploration: perforated subjects conventional %d/%d, detector %d/%d", summary["perforated_subjects.conventional"],
             len(ec.subjects), summary["perforated_subjects.detector"], len(ec.subjects))
    return summary
