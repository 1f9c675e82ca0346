"""The fold loop: protocol -> for each fold (data, the fold's stages fitted and predicted, test
metrics, then the same fitted stages scored on the fold's validation recordings) -> aggregation,
tables, mlflow. What a sweeper gets is a validation value (``val/<metric>``), never a test one.
Resumable: completed folds of an unfinished parent run are skipped, finished stages of an
interrupted fold are loaded and an interrupted stage continues from its ``last.ckpt``.
mlflow: a parent run per experiment, a nested run per fold and, in a fold of several stages, a run
per stage nested under the fold's (a resumed fold takes over the stage runs of its interrupted attempt)."""

from __future__ import annotations

import json
import logging
import os
import shutil
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import lightning as L
import pandas as pd
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from core.errors import ConfigError
from core.files import atomic_write_text
from datasets.seeding import named_seed
from pipelines.families.base import Family, FoldEvaluation, check_model_family, load_family
from pipelines.job_key import run_label
from pipelines.launch_ranks import share_plan
from pipelines.metrics_files import write_metrics
from pipelines.overrides import apply_overrides
from pipelines.protocols import Fold, build_folds
from pipelines.run_context import RunContext
from pipelines.stages import run_stages
from pipelines.tables import aggregate, write_table
from pipelines.tracking import COMMIT_TAG, SIZE_TAG, SKIPPED_TAG, Tracker, config_hash, git_commit, tracker_from_config
from pipelines.trial import pruned_reason, trial_run_tags

log = logging.getLogger(__name__)

VAL_PREFIX = "val/"  # metrics of the fold's validation recordings: what a sweeper may optimise
SKIPPED_FILE = "skipped.txt"       # the same reason in the fold's report folder (removed when the fold runs)

# Keys that do not change results and so stay out of the config hash.
_VOLATILE = ("tracking", "paths", "resume", "trainer.enable_progress_bar")


@dataclass
class FoldResult:
    name: str
    metrics: dict[str, float]
    artifacts: list[Path] = field(default_factory=list)


def write_evaluation_tables(evaluation: FoldEvaluation, out_dir: Path) -> list[Path]:
    """Write each table of a fold's evaluation as ``<out_dir>/<stem>.csv`` (atomically, no index
    column); the paths in the evaluation's order."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for stem, table in evaluation.tables.items():
        paths.append(out_dir / f"{stem}.csv")
        atomic_write_text(paths[-1], table.to_csv(index=False))
    return paths


def with_overrides(cfg: DictConfig, overrides: tuple[str, ...]) -> DictConfig:
    """``cfg`` with Hydra-style ``key=value`` overrides applied (a variant of the ``variants`` protocol)."""
    return apply_overrides(cfg, overrides)


def resolved(cfg: DictConfig) -> dict[str, Any]:
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


def experiment_hash(cfg: DictConfig) -> str:
    data = resolved(cfg)
    for key in _VOLATILE:
        parts = key.split(".")
        node = data
        for p in parts[:-1]:
            node = node.get(p, {})
        node.pop(parts[-1], None)
    return config_hash(data)


FOLD_METRICS_FILE = "fold_metrics.json"   # a completed fold's result metrics (its run also holds the training curves)


def completed_fold_metrics(run, fold_dir: Path) -> dict[str, float]:
    """The result metrics of a fold completed by an earlier attempt: as it wrote them (``fold_metrics.json``
    in its report folder); without the file (a run of an older version, another machine) the run's
    metrics less the training curves Lightning logged into it (epoch, losses and validation metrics per
    epoch, also under a stage's prefix, e.g. ``action-train_loss``), so a resumed experiment aggregates
    the keys of an uninterrupted one."""
    local = Path(fold_dir) / FOLD_METRICS_FILE
    if local.exists():
        return {k: float(v) for k, v in json.loads(local.read_text()).items()}

    def curve(key: str) -> bool:
        name = key.rsplit("-", 1)[-1] if "-" in key and "/" not in key else key
        return name in ("epoch", "train_loss", "val_loss", "step") or name.startswith(("val_", "train_", "lr"))

    return {k: v for k, v in run.data.metrics.items() if not curve(k)}


def fold_seed(seed: int, fold_name: str) -> int:
    """The random seed of one fold: from the experiment seed and the fold's name without its variant
    prefix, so a fold's result depends neither on the folds run before it (a resumed run, a skipped
    fold) nor on the experiment it is part of (the same model in Table II and Table III)."""
    return named_seed(seed, fold_name.rpartition("/")[2])


def run_fold(cfg: DictConfig, family: Family, store, fold: Fold, run_id: str, ckpt_dir: Path, out_dir: Path, resume: bool,
             tracker: Tracker | None = None, owner: bool = True, context: RunContext | None = None) -> FoldResult:
    """Fit the fold's stages (each a LightningModule or a ``FoldEstimator``, checkpoints under
    ``ckpt_dir``), predict the test recordings, evaluate. Every random stream is seeded from
    ``fold_seed`` first. With ``tracker``, the stages of a multi-stage fold have nested runs under
    ``run_id``, each given the fold metrics the family attributes to it (``Family.stage_metrics``); their
    checkpoints are then artifacts of the stage runs, not of the fold's run. A follower rank of a
    distributed launch (``owner=False``) never clears ``ckpt_dir``: rank 0 does."""
    if owner and not resume and ckpt_dir.exists():
        shutil.rmtree(ckpt_dir)
    seed = fold_seed(int(cfg.seed), fold.name)
    L.seed_everything(seed, workers=True, verbose=False)
    dm = family.datamodule(cfg, store, fold)
    dm.setup("fit")
    outputs = run_stages(cfg, family.stages(cfg, dm), dm, seed, run_id, ckpt_dir, resume, tracker, context)
    evaluation = family.evaluate_fold(cfg, dm, outputs, out_dir)
    files = write_evaluation_tables(evaluation, out_dir) + evaluation.plots
    metrics = evaluation.metrics
    metrics.update(outputs.fit_metrics())
    if fold.val:
        metrics.update(validation_metrics(cfg, family, store, fold, seed, run_id, ckpt_dir, out_dir / "validation"))
    metrics.update({"n_train_recordings": len(fold.train), "n_val_recordings": len(fold.val), "n_test_recordings": len(fold.test)})
    if outputs.runs and tracker is not None:
        for stage, stage_run in outputs.runs.items():
            tracker.log_metrics(stage_run, family.stage_metrics(stage, metrics))
        return FoldResult(fold.name, metrics, files)
    return FoldResult(fold.name, metrics, outputs.artifacts + files)


def validation_metrics(cfg: DictConfig, family: Family, store, fold: Fold, seed: int, run_id: str, ckpt_dir: Path,
                       out_dir: Path) -> dict[str, float]:
    """The fold's fitted stages scored on its validation recordings by the family's own evaluation:
    the datamodule is built again with the validation recordings as its test split (training and
    validation unchanged, so normalisation and anything tuned on validation are the same), the stages
    are loaded from their checkpoints (nothing is refitted), no plots. Keys ``val/<metric>``."""
    vcfg = with_overrides(cfg, ("evaluation.n_plots=0",))
    L.seed_everything(seed, workers=True, verbose=False)
    dm = family.datamodule(vcfg, store, replace(fold, test=fold.val))
    dm.setup("fit")
    stages_log = logging.getLogger(run_stages.__module__)
    level = stages_log.level
    stages_log.setLevel(logging.WARNING)   # the stages just fitted are reloaded: not "already fitted" news
    try:
        outputs = run_stages(vcfg, family.stages(vcfg, dm), dm, seed, run_id, ckpt_dir, resume=True)
    finally:
        stages_log.setLevel(level)
    evaluation = family.evaluate_fold(vcfg, dm, outputs, out_dir)
    write_evaluation_tables(evaluation, out_dir)
    return {VAL_PREFIX + k: v for k, v in evaluation.metrics.items()}


def skip_fold(tracker: Tracker, run_id: str, fold: Fold, reason: str, out_dir: Path) -> FoldResult:
    """Record a fold the family cannot run (``Family.skip_reason``): tag ``surgforce.skipped`` on its
    run (completed, no metrics) and ``<fold>/skipped.txt`` for the tables. A resumed experiment asks
    again, so a fold skipped before runs once the store has what it needs."""
    log.warning("fold %s skipped: %s", fold.name, reason)
    tracker.set_tags(run_id, {SKIPPED_TAG: reason[:4000]})
    atomic_write_text(out_dir / SKIPPED_FILE, reason)
    tracker.complete(run_id)
    return FoldResult(fold.name, {})


def fold_done(done, family: Family, fold_cfg: DictConfig, store, fold: Fold) -> bool:
    """A fold with a complete run that stays done (a fold skipped before that can run now is not)."""
    return done is not None and not (SKIPPED_TAG in done.data.tags and not family.skip_reason(fold_cfg, store, fold))


def launched_distributed(cfg: DictConfig) -> bool:
    """Whether other processes run this script too (torchrun / srun ranks, Lightning's ``ddp`` launcher)."""
    strategy = str(cfg.trainer.get("strategy", ""))
    return (int(os.environ.get("WORLD_SIZE", "1")) > 1 or int(os.environ.get("SLURM_NTASKS", "1")) > 1
            or (strategy.startswith("ddp") and "spawn" not in strategy))


def follow_experiment(cfg: DictConfig, family: Family, store, folds: list[Fold], context: RunContext) -> dict[str, float]:
    """A follower rank: the folds rank 0 runs (its plan), fitted together with it; nothing tracked,
    the reports in a scratch folder of this rank's; returns no metrics (rank 0 has them)."""
    ckpt_root = Path(cfg.paths.checkpoint_dir)
    plan = share_plan(ckpt_root, None)
    scratch = Path(tempfile.mkdtemp(prefix=f"surgforce-rank{context.rank}-"))
    log.info("rank %d follows rank 0's run %s (%d folds done)", context.rank, plan["parent"], len(plan["done"]))
    try:
        for fold in folds:
            fold_cfg = with_overrides(cfg, fold.overrides)
            if fold.name in plan["done"] or family.skip_reason(fold_cfg, store, fold):
                continue
            run_fold(fold_cfg, family, store, fold, "", ckpt_root / fold.name, scratch / fold.name, resume=bool(plan["resumed"]), owner=False,
                     context=context)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return {}


def run_experiment(cfg: DictConfig, context: RunContext | None = None) -> dict[str, float]:
    """Run every fold of ``cfg.protocol`` and return the aggregated metrics (``<m>.mean`` / ``.sd``);
    on a follower rank of a distributed launch, fit the same folds with rank 0 and return ``{}``.
    ``context``: the job's rank and fit callbacks (default: this process's, ``RunContext.detect``)."""
    L.seed_everything(int(cfg.seed), workers=True)
    family = load_family(cfg.dataset)
    check_model_family(cfg)
    store = family.ensure_store(cfg)
    folds = build_folds(store.manifest, resolved(cfg.protocol), int(cfg.seed))
    context = context if context is not None else RunContext.detect()
    if context.rank > 0:
        return follow_experiment(cfg, family, store, folds, context)
    tracker = tracker_from_config(cfg)
    chash = experiment_hash(cfg)
    tags = {"surgforce.family": cfg.dataset.family, "surgforce.model": cfg.model.name, "surgforce.experiment": cfg.name,
            "surgforce.protocol": cfg.protocol.name, SIZE_TAG: cfg.size, COMMIT_TAG: git_commit()}
    tags["surgforce.run_key"] = str(cfg.paths.run_key)   # the experiment name, or <name>/<overrides> for a sweep job
    tags.update(trial_run_tags(cfg))   # an Optuna trial: nested under the study's run
    parent, resumed = tracker.parent_run(run_label(str(cfg.paths.run_key)), chash, tags, resume=bool(cfg.resume))
    report_dir, ckpt_root = Path(cfg.paths.report_dir), Path(cfg.paths.checkpoint_dir)
    report_dir.mkdir(parents=True, exist_ok=True)
    completed = {f.name: tracker.completed_fold(parent, f.name) for f in folds}
    if launched_distributed(cfg):   # the other ranks fit the same folds (pipelines/launch_ranks.py)
        ckpt_root.mkdir(parents=True, exist_ok=True)
        share_plan(ckpt_root, {"parent": parent, "resumed": resumed,
                               "done": [f.name for f in folds if fold_done(completed[f.name], family, with_overrides(cfg, f.overrides), store, f)]})
    assignment = [f.as_dict() for f in folds]
    if not resumed:
        tracker.log_params(parent, resolved(cfg))
        tracker.log_dict(parent, resolved(cfg), "config.json")
        tracker.log_dict(parent, assignment, "folds.json")
    atomic_write_text(report_dir / "folds.json", json.dumps(assignment, indent=1))
    log.info("experiment %s: %d folds, parent run %s%s", cfg.name, len(folds), parent, " (resumed)" if resumed else "")
    results: list[FoldResult] = []
    try:
        for fold in tqdm(folds, desc=f"{cfg.name} folds", disable=True if len(folds) < 2 else None):   # None: on a terminal only
            done = completed[fold.name]
            fold_cfg = with_overrides(cfg, fold.overrides)
            if done is not None and not fold_done(done, family, fold_cfg, store, fold):
                log.info("fold %s was skipped in run %s and can run now: running it", fold.name, done.info.run_id)
                tracker.client.delete_run(done.info.run_id)  # the skipped run makes way for the real one
                done = None
            if done is not None:
                log.info("fold %s already complete in run %s: skipped", fold.name, done.info.run_id)
                results.append(FoldResult(fold.name, completed_fold_metrics(done, report_dir / fold.name)))
                continue
            run_id = tracker.nested_run(parent, fold.name, {"surgforce.variant": fold.variant} if fold.variant else None)
            if resumed:
                stale = tracker.close_interrupted(parent, fold.name, run_id)
                if stale:
                    log.info("fold %s: the interrupted run(s) %s marked KILLED", fold.name, ", ".join(stale))
            tracker.log_dict(run_id, fold.as_dict(), "fold.json")
            if fold.overrides:
                tracker.log_params(run_id, {"variant": fold.variant, "overrides": list(fold.overrides)})
            reason = family.skip_reason(fold_cfg, store, fold)
            if reason:
                results.append(skip_fold(tracker, run_id, fold, reason, report_dir / fold.name))
                continue
            (report_dir / fold.name / SKIPPED_FILE).unlink(missing_ok=True)  # a fold skipped before runs now
            try:
                res = run_fold(fold_cfg, family, store, fold, run_id, ckpt_root / fold.name, report_dir / fold.name, resume=resumed,
                               tracker=tracker, context=context)
            except BaseException as exc:
                tracker.fail(run_id, stopped=pruned_reason(exc))
                raise
            tracker.log_metrics(run_id, res.metrics)
            tracker.log_artifacts(run_id, res.artifacts)
            atomic_write_text(report_dir / fold.name / FOLD_METRICS_FILE, json.dumps(res.metrics, indent=1, sort_keys=True))
            tracker.log_dict(run_id, res.metrics, FOLD_METRICS_FILE)
            tracker.complete(run_id)
            results.append(res)
    except BaseException as exc:
        tracker.fail(parent, stopped=pruned_reason(exc))   # a pruned trial's runs are KILLED, tagged surgforce.pruned
        raise
    agg = aggregate_results(results)
    agg.update(convergence_summary(results))
    if agg.get("convergence.folds_still_improving"):
        log.warning("%d of %d trained folds ended at their training budget while still improving: %s (raise trainer.max_steps / max_epochs)",
                    int(agg["convergence.folds_still_improving"]), int(agg["convergence.folds_trained"]),
                    ", ".join(r.name for r in results if r.metrics.get("convergence.n_still_improving", 0) > 0))
    paths = write_fold_table(results, report_dir / "folds_table", cfg, family.main_metrics)
    paths += family.experiment_tables(cfg, [(r.name, r.metrics) for r in results], report_dir)
    tracker.log_metrics(parent, agg)
    tracker.log_artifacts(parent, paths + [report_dir / "folds.json"], "tables")
    write_metrics(cfg.paths.metrics_file, agg, headline_keys(cfg, family.main_metrics), digits=6,
                  headline_file=cfg.paths.headline_file)
    tracker.complete(parent)
    return agg


def headline_keys(cfg: DictConfig, main_metrics: tuple[str, ...]) -> list[str]:
    """The headline of an experiment's metrics: the validation objective, the folds that ended while
    improving, the means of the family's main metrics (the table's columns)."""
    return [str(cfg.optimize_metric), "convergence.folds_still_improving", *(f"{m}.mean" for m in main_metrics)]


def check_objective(key: str) -> None:
    """Refuse a test metric as the sweep objective (before anything is trained)."""
    if not (key.startswith(VAL_PREFIX) or f"/{VAL_PREFIX}" in key):
        raise ConfigError(f"optimize_metric '{key}' is a test metric; a sweeper must get a validation value: "
                         f"optimize_metric={VAL_PREFIX}{key.rpartition('/')[2]} (with protocol.val_fraction > 0)")


def objective(metrics: dict[str, float], key: str) -> float:
    """The value a sweeper optimises: a validation metric (``val/<metric>.mean``; a test metric is
    refused, selecting on test recordings would make every test figure optimistic). A variants
    experiment has one value per variant ('<variant>/val/<metric>.mean'): name one; a key that is
    absent gives NaN with a warning that lists the candidates."""
    check_objective(key)
    if key in metrics:
        return float(metrics[key])
    candidates = sorted(k for k in metrics if k.endswith("/" + key))
    hint = (f" (per variant: {', '.join(candidates)})" if candidates else
            " (no validation recordings? the protocol's val_fraction must be > 0)" if not any(VAL_PREFIX in k for k in metrics) else "")
    log.warning("optimize_metric '%s' is not among the results%s; returning NaN", key, hint)
    return float("nan")


def convergence_summary(results: list[FoldResult]) -> dict[str, float]:
    """``convergence.folds_trained`` (folds with a trained stage) and ``convergence.folds_still_improving``
    (folds one of whose stages ended at its budget while its validation metric still improved: a
    budget to raise)."""
    trained = [r for r in results if "convergence.n_still_improving" in r.metrics]
    if not trained:
        return {}
    hit = [r.name for r in trained if r.metrics["convergence.n_still_improving"] > 0]
    return {"convergence.folds_trained": float(len(trained)), "convergence.folds_still_improving": float(len(hit))}


def convergence_footnote(metrics: dict[str, float]) -> str:
    """The sentence every table footnote carries about training budgets ('' when nothing was trained)."""
    n = metrics.get("convergence.folds_trained")
    if not n:
        return ""
    k = int(metrics.get("convergence.folds_still_improving", 0))
    return (f"Convergence: {k} of {int(n)} trained folds ended at their step / epoch budget while the validation metric "
            f"was still improving{' (a budget to raise)' if k else ''}.")


def aggregate_results(results: list[FoldResult]) -> dict[str, float]:
    """Mean / SD over folds; with variants (folds named '<variant>/<fold>') per variant, as
    '<variant>/<metric>.mean', since an average over different models means nothing."""
    variants = sorted({r.name.rpartition("/")[0] for r in results})
    if variants == [""]:
        return aggregate([r.metrics for r in results])
    out: dict[str, float] = {}
    for v in variants:
        for k, val in aggregate([r.metrics for r in results if r.name.rpartition("/")[0] == v]).items():
            out[f"{v}/{k}"] = val
    return out


def write_fold_table(results: list[FoldResult], stem: Path, cfg: DictConfig, main_metrics: tuple[str, ...]) -> list[Path]:
    """One row per fold plus the mean +- SD row, for the family's main metrics (test recordings) and
    the validation metric a sweeper gets (``optimize_metric`` without its variant and ``.mean``)."""
    selected = str(cfg.get("optimize_metric") or "")
    selected = selected[selected.find(VAL_PREFIX):].removesuffix(".mean") if VAL_PREFIX in selected else ""
    keys = [k for k in (*main_metrics, selected) if k and any(k in r.metrics for r in results)]
    rows = [{"fold": r.name, **{k: r.metrics.get(k) for k in keys}} for r in results]
    df = pd.DataFrame(rows)
    variants = sorted({r.name.rpartition("/")[0] for r in results})
    for v in variants:
        agg = aggregate([r.metrics for r in results if r.name.rpartition("/")[0] == v])
        df.loc[len(df)] = {"fold": f"{v}/mean" if v else "mean", **{k: agg.get(f"{k}.mean") for k in keys}}
        df.loc[len(df)] = {"fold": f"{v}/sd" if v else "sd", **{k: agg.get(f"{k}.sd") for k in keys}}
    notes = [f"{selected}: on the validation recordings of each fold (what a sweeper optimises)" if selected in keys else "",
             convergence_footnote(convergence_summary(results))]
    return write_table(df.round(4), stem, title=f"{cfg.name}: per-fold test metrics", footnote=" ".join(n for n in notes if n))
