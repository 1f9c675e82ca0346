"""What ``evaluate.py`` does: the closed-loop replay study (``replay.replay_study``), tables regenerated
from logged mlflow runs (no retraining), and evaluation of a saved checkpoint on a store."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pandas as pd
import torch
from omegaconf import DictConfig

from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec, ms_to_samples
from datasets.store.reader import open_store
from datasets.store.writer import atomic_write_text
from models.scleral.warning_module import WarningModule
from pipelines.families.scleral.evaluation import collect_predictions, evaluate_predictions
from pipelines.families.scleral.replay import CONDITIONS, replay_study
from pipelines.tables import mean_sd, write_table
from pipelines.tracking import completed_experiment_runs, latest_parent_runs

log = logging.getLogger(__name__)

__all__ = ["evaluate_checkpoint", "replay_study", "tables_from_runs"]

COMPARISON_METRICS = (
    ("beta", 3), ("warning_time_median_s", 3), ("false_alarms_per_min", 2), ("precision", 3), ("recall", 3),
    ("f1", 3), ("auroc", 3),
)


def tables_from_runs(cfg: DictConfig) -> pd.DataFrame:
    """Model comparison (mean +- SD over folds) and replay tables from completed mlflow runs."""
    tracker, experiments = completed_experiment_runs(cfg)
    rows = []
    for exp in experiments:
        run = exp.parent
        m = run.data.metrics
        params = run.data.params
        row = {"experiment": exp.name, "model": run.data.tags.get("surgforce.model", "?"),
               "horizon_ms": params.get("dataset.label.horizon_ms", "?"), "protocol": run.data.tags.get("surgforce.protocol", "?"),
               "folds": len(exp.folds)}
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
