"""What ``evaluate.py`` does: the closed-loop replay study, tables regenerated from logged mlflow
runs (no retraining), and evaluation of a saved checkpoint on a store."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec, ms_to_samples
from datasets.scleral.fbg import FBGCalibration, calibration_validation
from datasets.store.reader import open_store
from datasets.store.writer import atomic_write_text
from models.warning_module import WarningModule
from pipelines.families.scleral import collect_predictions, evaluate_predictions
from pipelines.plots import plot_calibration
from pipelines.replay import CONDITIONS, alpha_ordering, replay_frame, replay_plots, replay_tables, run_replay
from pipelines.tables import mean_sd, write_table
from pipelines.tracking import COMPLETE_TAG, KIND_TAG, Tracker, config_hash

log = logging.getLogger(__name__)

COMPARISON_METRICS = (
    ("beta", 3), ("warning_time_median_s", 3), ("false_alarms_per_min", 2), ("precision", 3), ("recall", 3),
    ("f1", 3), ("auroc", 3),
)


def replay_study(cfg: DictConfig) -> dict[str, float]:
    """Run the replay, write Tables I-III (+ operating time, calibration report), log to mlflow."""
    rc = cfg.replay
    out = Path(cfg.paths.report_dir)
    out.mkdir(parents=True, exist_ok=True)
    results = run_replay(
        list(rc.users), int(rc.reps), dict(rc.checkpoints), float(cfg.dataset.label.threshold_mN),
        dict(rc.horizons_ms), float(cfg.dataset.events.merge_gap_ms), seed=int(rc.seed),
    )
    frame = replay_frame(results)
    tables = replay_tables(frame, out)
    merge_gap = ms_to_samples(cfg.dataset.events.merge_gap_ms, cfg.dataset.sample_rate_hz)
    plots = replay_plots(results, tables, out, float(cfg.dataset.label.threshold_mN), merge_gap)
    calib = calibration_validation(FBGCalibration.from_config(cfg.dataset.calibration), seed=int(rc.seed))
    plots.append(plot_calibration(calib["applied_mN"], calib["computed_mN"], calib["rmse_mN"], out / "fbg_calibration.png"))
    ordering = alpha_ordering(frame)
    summary = {
        "calibration_rmse_mN": calib["rmse_mN"],
        "alpha_order_users_ok": float(sum(ordering.values())),
        "n_users": float(len(ordering)),
    }
    for cond in CONDITIONS:
        c = frame[frame["condition"] == cond]
        summary[f"alpha.{cond}"] = float(c["alpha"].mean())
        summary[f"duration_s.{cond}"] = float(c["duration_s"].mean())
        if cond != "C0" and c["n_events"].sum():
            summary[f"beta.{cond}"] = float(c["n_predicted"].sum() / c["n_events"].sum())
            wt = np.concatenate([np.asarray(w, float) for w in c["warning_times_s"]])
            if len(wt):
                summary[f"warning_time_mean_s.{cond}"] = float(wt.mean())
    atomic_write_text(Path(cfg.paths.metrics_file), json.dumps(summary, indent=1, sort_keys=True))
    atomic_write_text(out / "replay_trials.csv", frame.drop(columns=["warning_times_s"]).to_csv(index=False))

    tracker = Tracker(cfg.tracking.uri, cfg.tracking.experiment, cfg.tracking.get("artifact_location"))
    container = OmegaConf.to_container(cfg, resolve=True)
    parent, _ = tracker.parent_run(cfg.name, config_hash(container), {"surgforce.family": "scleral", "surgforce.experiment": cfg.name}, resume=False)
    tracker.set_tags(parent, {KIND_TAG: "replay"})
    tracker.log_params(parent, {"replay": container["replay"], "dataset.label": container["dataset"]["label"]})
    for cond in CONDITIONS:
        run = tracker.nested_run(parent, cond)
        c = frame[frame["condition"] == cond]
        m = {f"alpha.{u}": float(g["alpha"].mean()) for u, g in c.groupby("user")}
        m.update({f"n_events.{u}": float(g["n_events"].sum()) for u, g in c.groupby("user")})
        m.update({f"n_predicted.{u}": float(g["n_predicted"].sum()) for u, g in c.groupby("user")})
        m.update({f"duration_s.{u}": float(g["duration_s"].mean()) for u, g in c.groupby("user")})
        tracker.log_metrics(run, m)
        tracker.complete(run)
    tracker.log_metrics(parent, summary)
    tracker.log_artifacts(parent, [out])
    tracker.complete(parent)
    log.info("replay: alpha C0..C3 = %s, ordering ok for %d/%d users",
             [round(summary[f"alpha.{c}"], 4) for c in CONDITIONS], int(summary["alpha_order_users_ok"]), len(ordering))
    return summary


def latest_parent_runs(tracker: Tracker, names: list[str] | None, kind: str = "parent") -> dict[str, object]:
    """The latest completed parent run of each experiment name (all names when ``names`` is None)."""
    runs = tracker.client.search_runs(
        [tracker.experiment_id], filter_string=f"tags.`{KIND_TAG}` = '{kind}' and tags.`{COMPLETE_TAG}` = '1'",
        order_by=["attributes.start_time DESC"], max_results=5000,
    )
    latest: dict[str, object] = {}
    for run in runs:
        name = run.data.tags.get("surgforce.experiment", run.info.run_name)
        if (names is None or name in names) and name not in latest:
            latest[name] = run
    return latest


def completed_experiments(cfg: DictConfig) -> tuple[Tracker, list[str] | None, dict[str, object]]:
    """The tracker of ``cfg.tracking``, the experiment names asked for (``cfg.tables.experiments``,
    None for all) and the latest completed parent run of each; an error when there is none."""
    tracker = Tracker(cfg.tracking.uri, cfg.tracking.experiment, cfg.tracking.get("artifact_location"))
    names = list(cfg.tables.experiments) if cfg.tables.get("experiments") else None
    parents = latest_parent_runs(tracker, names)
    if not parents:
        raise RuntimeError(f"no completed experiment runs in mlflow experiment '{cfg.tracking.experiment}' at {cfg.tracking.uri}; run train.py first")
    return tracker, names, parents


def completed_children(tracker: Tracker, run_id: str) -> list:
    """The completed nested (fold) runs of a parent run, in the order they ran (the protocol's)."""
    children = [c for c in tracker.child_runs(run_id) if c.data.tags.get(COMPLETE_TAG) == "1"]
    return sorted(children, key=lambda c: c.info.start_time)


def tables_from_runs(cfg: DictConfig) -> pd.DataFrame:
    """Model comparison (mean +- SD over folds) and replay tables from completed mlflow runs."""
    tracker, names, parents = completed_experiments(cfg)
    rows = []
    for name in (names or sorted(parents)):
        if name not in parents:
            log.warning("experiment %s has no completed run; left out of the table", name)
            continue
        run = parents[name]
        m = run.data.metrics
        params = run.data.params
        row = {"experiment": name, "model": run.data.tags.get("surgforce.model", "?"),
               "horizon_ms": params.get("dataset.label.horizon_ms", "?"), "protocol": run.data.tags.get("surgforce.protocol", "?"),
               "folds": len(completed_children(tracker, run.info.run_id))}
        for key, digits in COMPARISON_METRICS:
            row[key] = mean_sd(m.get(f"{key}.mean", float("nan")), m.get(f"{key}.sd"), digits)
        rows.append(row)
    df = pd.DataFrame(rows)
    out = Path(cfg.paths.report_dir)
    write_table(df, out / "model_comparison", title="Early-warning models on held-out users (mean ± SD over folds)",
                footnote="beta: predicted / unsafe events; warning time: median over predicted events (s); false alarms per minute of test time.")
    replays = latest_parent_runs(tracker, None, kind="replay")
    if replays:
        run = sorted(replays.values(), key=lambda r: r.info.start_time)[-1]
        by_cond = {c.data.tags.get("surgforce.fold"): c.data.metrics for c in tracker.child_runs(run.info.run_id)}
        users = sorted({k.split(".", 1)[1] for m in by_cond.values() for k in m if k.startswith("alpha.")})
        t1 = pd.DataFrame([{"user": u, **{c: round(100 * by_cond[c][f"alpha.{u}"], 2) for c in CONDITIONS if c in by_cond}} for u in users])
        write_table(t1, out / "table1_alpha_from_runs", title="Table I: unsafe force time percentage alpha (%)", footnote=f"from mlflow run {run.info.run_id}")
        t2 = pd.DataFrame([{"user": u, **{c: _ratio(by_cond[c], u) for c in CONDITIONS[1:] if c in by_cond}} for u in users])
        write_table(t2, out / "table2_beta_from_runs", title="Table II: successful prediction rate beta", footnote=f"from mlflow run {run.info.run_id}")
    log.info("tables written to %s", out)
    return df


def _ratio(m: dict, user: str) -> str:
    n, p = m.get(f"n_events.{user}", 0.0), m.get(f"n_predicted.{user}", 0.0)
    return f"{p / n:.3f} ({int(p)}/{int(n)})" if n else "-"


def evaluate_checkpoint(cfg: DictConfig) -> dict[str, float]:
    """Metrics of a saved checkpoint on (a subset of) a store's recordings."""
    cc = cfg.checkpoint
    module = WarningModule.load_from_checkpoint(str(cc.path), map_location="cpu").eval()
    spec = WarningTaskSpec.from_dict(module.hparams.task)
    store = open_store(cc.store or cfg.dataset.store)
    man = store.manifest
    if cc.get("users"):
        man = man[man["user"].astype(str).isin([str(u) for u in cc.users])]
    ids = list(man["recording_id"])
    if not ids:
        raise ValueError(f"no recordings selected in {store.path} (users={cc.get('users')})")
    dm = ScleralWarningDataModule(store, [], [], ids, spec, eval_batch_size=int(cfg.dataset.loader.eval_batch_size))
    dm.setup()
    with torch.inference_mode():
        preds = [module.predict_step(b, i) for i, b in enumerate(dm.predict_dataloader())]
    table = collect_predictions(preds, ids)
    merge_gap = ms_to_samples(cfg.dataset.events.merge_gap_ms, spec.sample_rate_hz)
    metrics, _ = evaluate_predictions(table, {r: dm.magnitude(r) for r in ids}, spec, merge_gap, store.manifest)
    out = Path(cfg.paths.report_dir)
    atomic_write_text(out / "checkpoint_metrics.json", json.dumps(metrics, indent=1, sort_keys=True))
    log.info("checkpoint %s on %d recordings: %s", cc.path, len(ids), {k: round(v, 4) for k, v in metrics.items() if "." not in k})
    return metrics
