"""Queries of completed runs: the latest completed parent run of each experiment and its completed
fold runs, and the tidy results table every family's tables start from (with its readers: per fold,
per experiment, experiments joined fold by fold)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

from omegaconf import DictConfig

from core.errors import ConfigError, MissingRunError
from pipelines.tracking.client import COMPLETE_TAG, FOLD_TAG, KIND_TAG, SIZE_TAG, SKIPPED_TAG, Tracker, tracker_from_config

log = logging.getLogger(__name__)


def latest_parent_runs(tracker: Tracker, names: list[str] | None, kind: str = "parent", size: str | None = None) -> dict[str, object]:
    """The latest completed parent run of each experiment name (all names when ``names`` is None),
    of data size ``size`` when given (its ``surgforce.size`` tag; a run without the tag counts).
    Only a run of the experiment itself counts: a sweep's job or an Optuna trial (its run key is
    ``<name>/<overrides>``) is a variation of the recipe, not its result, and never fills a table."""
    runs = tracker.client.search_runs(
        [tracker.experiment_id], filter_string=f"tags.`{KIND_TAG}` = '{kind}' and tags.`{COMPLETE_TAG}` = '1'",
        order_by=["attributes.start_time DESC"], max_results=5000,
    )
    latest: dict[str, object] = {}
    for run in runs:
        name = run.data.tags.get("surgforce.experiment", run.info.run_name)
        if run.data.tags.get("surgforce.run_key", name) != name:
            continue
        if size is not None and run.data.tags.get(SIZE_TAG, size) != str(size):
            continue
        if (names is None or name in names) and name not in latest:
            latest[name] = run
    return latest


def other_sizes(tracker: Tracker, names: list[str] | None, size: str) -> dict[str, list[str]]:
    """experiment -> the sizes of its completed runs other than ``size`` (for a message)."""
    out: dict[str, set[str]] = {}
    for run in tracker.client.search_runs([tracker.experiment_id], filter_string=f"tags.`{KIND_TAG}` = 'parent' and tags.`{COMPLETE_TAG}` = '1'",
                                          max_results=5000):
        name = run.data.tags.get("surgforce.experiment", run.info.run_name)
        other = run.data.tags.get(SIZE_TAG)
        if other and other != str(size) and (names is None or name in names) and run.data.tags.get("surgforce.run_key", name) == name:
            out.setdefault(name, set()).add(other)
    return {k: sorted(v) for k, v in out.items()}


def completed_experiments(cfg: DictConfig) -> tuple[Tracker, list[str] | None, dict[str, object]]:
    """The tracker of ``cfg.tracking``, the experiment names asked for (``cfg.tables.experiments``,
    None for all) and the latest completed parent run of each; an error when there is none."""
    tracker = tracker_from_config(cfg)
    names = list(cfg.tables.experiments) if cfg.tables.get("experiments") else None
    size = str(cfg.size) if cfg.get("size") is not None else None
    parents = latest_parent_runs(tracker, names, size=size)
    if not parents:
        others = other_sizes(tracker, names, size) if size is not None else {}
        if others:
            sizes = sorted({s for v in others.values() for s in v})
            raise MissingRunError(f"no completed experiment run of size '{size}' in mlflow experiment '{cfg.tracking.experiment}' at "
                               f"{cfg.tracking.uri}; there are runs of size {', '.join(sizes)} ({', '.join(sorted(others))}): "
                               f"give size={sizes[0]} for their tables, or train at size={size}")
        raise MissingRunError(f"no completed experiment runs in mlflow experiment '{cfg.tracking.experiment}' at {cfg.tracking.uri}; run train.py first")
    return tracker, names, parents


def completed_children(tracker: Tracker, run_id: str) -> list:
    """The completed nested (fold) runs of a parent run, in the order they ran (the protocol's)."""
    children = [c for c in tracker.child_runs(run_id) if c.data.tags.get(COMPLETE_TAG) == "1"]
    return sorted(children, key=lambda c: c.info.start_time)


@dataclass
class ExperimentRuns:
    """One experiment as the tables read it: its latest completed parent run and the completed fold
    runs under it, in the order they ran."""

    name: str
    parent: Any
    folds: list


def joined_experiments(cfg: DictConfig, experiments: list[ExperimentRuns]) -> list[tuple[ExperimentRuns, list[ExperimentRuns]]]:
    """``experiments`` as (host, its joined parts) per ``cfg.dataset.report_joined`` ({host: [part, ...]}):
    a part is not reported on its own; a part without a completed run leaves its rows out of the
    host's tables (warned, naming the command that runs it)."""
    joined = {str(k): [str(v) for v in vs] for k, vs in (cfg.dataset.get("report_joined") or {}).items()}
    by_name = {e.name: e for e in experiments}
    parts = {p for ps in joined.values() for p in ps}
    out = []
    for e in experiments:
        if e.name in parts:
            continue
        for p in joined.get(e.name, []):
            if p not in by_name:
                log.warning("experiment %s is reported with %s, which has no completed run: its rows are left out "
                            "(python train.py experiment=%s)", e.name, p, p)
        out.append((e, [by_name[p] for p in joined.get(e.name, []) if p in by_name]))
    return out


def completed_experiment_runs(cfg: DictConfig) -> tuple[Tracker, list[ExperimentRuns]]:
    """The experiments of ``cfg.tables.experiments`` (all, by name, when null) that have a completed
    parent run, in table order; a listed experiment without one is left out with a warning."""
    tracker, names, parents = completed_experiments(cfg)
    out = []
    for name in names or sorted(parents):
        if name not in parents:
            others = other_sizes(tracker, [name], str(cfg.size)).get(name) if cfg.get("size") is not None else None
            log.warning("experiment %s has no completed run%s in %s; left out of the tables%s", name,
                        f" of size {cfg.size}" if cfg.get("size") is not None else "", cfg.tracking.uri,
                        f" (it has runs of size {', '.join(others)})" if others else "")
            continue
        out.append(ExperimentRuns(name, parents[name], completed_children(tracker, parents[name].info.run_id)))
    return tracker, out


RESULT_COLUMNS = ["experiment", "fold", "metric", "value", "run_id", "parent_run_id", "size", "artifact_uri", "skipped"]


def results_table(cfg: DictConfig, experiments: list[ExperimentRuns] | None = None) -> Any:
    """The results of ``cfg.tables.experiments`` (all completed experiments when null) as one tidy
    table, one row per experiment x fold x metric: columns ``experiment``, ``fold``, ``metric``,
    ``value``, ``run_id`` (the fold's run), ``parent_run_id``, ``size``, ``artifact_uri`` (the run's
    artifacts: predictions, per-recording tables, plots) and ``skipped`` (why the fold loop skipped the
    fold, else None; such a fold has one row, metric None). The experiment's own metrics (its parent
    run's: the aggregates over folds) follow its folds with fold None and run_id the parent's. What
    every table builder starts from (``fold_metrics``, ``experiment_metrics``, ``fold_runs``); folds in
    protocol order. ``experiments``: those ``completed_experiment_runs(cfg)`` already found (a builder
    that also reads their parent runs' parameters), else they are looked up."""
    import pandas as pd

    if experiments is None:
        _, experiments = completed_experiment_runs(cfg)
    rows = []
    for e in experiments:
        size = e.parent.data.tags.get(SIZE_TAG)
        for run, fold in [*((c, c.data.tags.get(FOLD_TAG, c.info.run_name)) for c in e.folds), (e.parent, None)]:
            common = {"experiment": e.name, "fold": fold, "run_id": run.info.run_id, "parent_run_id": e.parent.info.run_id, "size": size,
                      "artifact_uri": run.info.artifact_uri, "skipped": run.data.tags.get(SKIPPED_TAG) if fold is not None else None}
            metrics = sorted(run.data.metrics.items())
            if not metrics and fold is not None:   # a fold without metrics (skipped) is still one of the experiment's folds
                rows.append({**common, "metric": None, "value": float("nan")})
            rows += [{**common, "metric": k, "value": float(v)} for k, v in metrics]
    return pd.DataFrame(rows, columns=RESULT_COLUMNS)


def _rows(table: Any, experiment: str, folds: bool) -> Any:
    """The rows of ``experiment`` in a tidy ``results_table``: its folds' (``folds``) or its own run's (fold None)."""
    of_folds = table["fold"].notna()
    return table[(table["experiment"] == experiment) & (of_folds if folds else ~of_folds)]


def fold_metrics(table: Any, experiment: str) -> list[tuple[str, dict[str, float]]]:
    """(fold, {metric: value}) of ``experiment`` in a tidy ``results_table``, folds in protocol order
    (a skipped fold: no metrics)."""
    rows = _rows(table, experiment, folds=True)
    out: dict[str, dict[str, float]] = {}
    for fold, metric, value in zip(rows["fold"], rows["metric"], rows["value"], strict=True):
        metrics = out.setdefault(str(fold), {})
        if isinstance(metric, str):   # None (NaN once pandas has it) on a skipped fold's row
            metrics[metric] = float(value)
    return list(out.items())


def experiment_metrics(table: Any, experiment: str) -> dict[str, float]:
    """{metric: value} of ``experiment``'s own run in a tidy ``results_table`` (the aggregates over its
    folds the fold loop logged, ``<metric>.mean`` / ``.sd``, and its convergence counts)."""
    rows = _rows(table, experiment, folds=False)
    return {str(k): float(v) for k, v in zip(rows["metric"], rows["value"], strict=True)}


def fold_runs(table: Any, experiment: str) -> Any:
    """One row per fold of ``experiment`` in a tidy ``results_table``, in protocol order: ``fold``,
    ``run_id``, ``artifact_uri``, ``skipped``."""
    rows = _rows(table, experiment, folds=True)
    return rows.drop_duplicates("fold")[["fold", "run_id", "artifact_uri", "skipped"]].reset_index(drop=True)


def joined_fold_metrics(table: Any, host: str, guests: list[str]) -> list[tuple[str, dict[str, float]]]:
    """The host's (fold, metrics) with the metrics of each guest's run of the same fold added, from a
    tidy ``results_table``: one experiment split into parts that train side by side (the same protocol
    and folds, other stages; ``dataset.report_joined``). The fold's own facts (frame counts) must agree
    and its convergence counts add up; a fold a guest lacks, or a method metric two parts both report,
    is an error."""
    out = fold_metrics(table, host)
    for guest in guests:
        theirs = dict(fold_metrics(table, guest))
        missing = [f for f, _ in out if f not in theirs]
        if missing:
            raise ConfigError(f"experiment {guest} (joined to {host}) has no completed fold {missing[:3]}: run it to the end")
        for fold, metrics in out:
            other = theirs[fold]
            common = set(metrics) & set(other) - {"epoch"}
            counts = {k for k in common if k.startswith("convergence.n_")}     # per-stage counts of the fold: summed
            clash = sorted(k for k in common - counts if not (metrics[k] == other[k] or (metrics[k] != metrics[k] and other[k] != other[k])))
            if clash:
                raise ConfigError(f"experiments {host} and {guest} both report {clash[:3]} in fold {fold} with other "
                                 "values: joined parts must run different stages on the same data")
            metrics.update({k: metrics[k] + other[k] for k in counts})
            metrics.update({k: v for k, v in other.items() if k not in metrics})
    return out
