"""MLflow tracking: one parent run per experiment, one nested run per fold and, for a fold of
several stages, one nested run per stage under the fold's run; batched logging.

Nesting uses the ``mlflow.parentRunId`` tag (what the UI reads), so Lightning's ``MLFlowLogger``
can write a fold's (and a stage's) training curves into the nested run by its id. A parent run is
found again by the hash of its resolved config, which makes an interrupted experiment resumable:
folds tagged complete are skipped (an interrupted fold runs again in a new fold run, the failed one
kept), and the stage runs of the interrupted attempt move under the new fold run (not duplicated).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import logging
import re
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mlflow
from mlflow.entities import Metric, Param, RunTag
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient
from mlflow.utils.time import get_current_time_millis
from omegaconf import DictConfig, OmegaConf

PARENT_TAG = "mlflow.parentRunId"
HASH_TAG = "surgforce.config_hash"
SIZE_TAG = "surgforce.size"              # a parent run: the data size it ran at (tables select their size)
COMMIT_TAG = "surgforce.commit"          # a parent run: the git commit of the code (``-dirty`` with uncommitted changes)
FOLD_TAG = "surgforce.fold"
COMPLETE_TAG = "surgforce.complete"
KIND_TAG = "surgforce.kind"
STAGE_TAG = "surgforce.stage"
STUDY_TAG = "surgforce.study"            # a study run (kind 'study') and its trials' parent runs: the study's name
STORAGE_TAG = "surgforce.study_storage"  # a study run: its optuna storage URL
STOPPED_TAG = "surgforce.pruned"         # a run stopped on purpose (a pruned trial): why; its status is KILLED

log = logging.getLogger(__name__)


def git_commit() -> str:
    """The code's git commit (``<sha>-dirty`` with uncommitted changes to tracked files), 'unknown'
    outside a git checkout: tagged on parent runs, so a table names the code that made it."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root, capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{sha}-dirty" if dirty else sha


def config_hash(config: dict[str, Any]) -> str:
    """Stable short hash of a (resolved, container) config."""
    blob = json.dumps(config, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """{'a': {'b': 1}} -> {'a.b': 1}; lists stay values."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


_CREDENTIALS = re.compile(r"(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*://[^/@:\s]+):[^@/\s]+@")


def redact_credentials(value: Any) -> Any:
    """``value`` (a string, or dicts / lists of them) with the password of every URL replaced by ``***``
    (``postgresql://user:secret@host/db`` -> ``postgresql://user:***@host/db``): what goes to mlflow
    and the logs never carries a database password (an Optuna storage, a tracking URI)."""
    if isinstance(value, str):
        return _CREDENTIALS.sub(r"\g<scheme>:***@", value)
    if isinstance(value, dict):
        return {k: redact_credentials(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(redact_credentials(v) for v in value)
    return value


class Tracker:
    """Thin layer over ``MlflowClient`` with batched metric / param logging."""

    def __init__(self, tracking_uri: str, experiment: str, artifact_location: str | None = None) -> None:
        self.uri = tracking_uri
        mlflow.set_tracking_uri(tracking_uri)
        # Parallel jobs (joblib launcher, DDP ranks) may open a new SQLite store at the same time:
        # creating its schema and the experiment happens under a file lock.
        with _sqlite_lock(tracking_uri):
            self.client = MlflowClient(tracking_uri)
            self.client.search_experiments(max_results=1)  # creates the schema on first use
            exp = self.client.get_experiment_by_name(experiment)
            if exp is None:
                loc = None
                if artifact_location:
                    Path(artifact_location).mkdir(parents=True, exist_ok=True)
                    loc = Path(artifact_location).resolve().as_uri()
                try:
                    self.experiment_id = self.client.create_experiment(experiment, artifact_location=loc)
                except MlflowException as exc:   # a parallel job on a tracking server created it first
                    if exc.error_code != "RESOURCE_ALREADY_EXISTS":
                        raise
                    self.experiment_id = self.client.get_experiment_by_name(experiment).experiment_id
            else:
                self.experiment_id = exp.experiment_id
        self.experiment_name = experiment

    # -- runs ---------------------------------------------------------------------------------
    def parent_run(self, name: str, chash: str, tags: dict[str, str], resume: bool = True) -> tuple[str, bool]:
        """Id of the parent run for this config; an unfinished one with the same hash is resumed.
        Returns (run_id, resumed)."""
        if resume:
            found = self.client.search_runs(
                [self.experiment_id],
                filter_string=f"tags.`{HASH_TAG}` = '{chash}' and tags.`{KIND_TAG}` = 'parent'",
                order_by=["attributes.start_time DESC"],
                max_results=1,
            )
            if found and found[0].data.tags.get(COMPLETE_TAG) != "1":
                run_id = found[0].info.run_id
                self.client.update_run(run_id, status="RUNNING")
                return run_id, True
        run = self.client.create_run(self.experiment_id, run_name=name, tags={HASH_TAG: chash, KIND_TAG: "parent", **tags})
        return run.info.run_id, False

    def study_run(self, study: str, storage: str, tags: dict[str, str]) -> tuple[str, bool]:
        """The run of an Optuna study (``surgforce.kind = study``), found again by study name and storage
        (a resumed study keeps its one run, set running again), else a new one. Returns (run_id, resumed)."""
        storage = redact_credentials(storage)
        found = self.client.search_runs(
            [self.experiment_id],
            filter_string=f"tags.`{KIND_TAG}` = 'study' and tags.`{STUDY_TAG}` = '{study}' and tags.`{STORAGE_TAG}` = '{storage}'",
            order_by=["attributes.start_time DESC"], max_results=1,
        )
        if found:
            run_id = found[0].info.run_id
            self.client.update_run(run_id, status="RUNNING")
            self.client.set_tag(run_id, COMPLETE_TAG, "0")
            return run_id, True
        run = self.client.create_run(self.experiment_id, run_name=study, tags={KIND_TAG: "study", STUDY_TAG: study, STORAGE_TAG: storage, **tags})
        return run.info.run_id, False

    def child_runs(self, parent_id: str) -> list:
        return self.client.search_runs([self.experiment_id], filter_string=f"tags.`{PARENT_TAG}` = '{parent_id}'", max_results=5000)

    def completed_fold(self, parent_id: str, fold: str):
        """The completed nested run of ``fold`` under ``parent_id``, or None."""
        for run in self.child_runs(parent_id):
            if run.data.tags.get(FOLD_TAG) == fold and run.data.tags.get(COMPLETE_TAG) == "1":
                return run
        return None

    def nested_run(self, parent_id: str, name: str, tags: dict[str, str] | None = None) -> str:
        run = self.client.create_run(
            self.experiment_id, run_name=name, tags={PARENT_TAG: parent_id, FOLD_TAG: name, KIND_TAG: "fold", **(tags or {})}
        )
        return run.info.run_id

    def stage_run(self, fold_run_id: str, stage: str) -> tuple[str, bool]:
        """The nested run of ``stage`` under a fold's run. A resumed fold (a new fold run beside the
        failed one of the interrupted attempt) takes over the stage's run of that attempt: it is
        moved under ``fold_run_id`` (and set running again when unfinished), not duplicated; else a
        new run. Returns (run_id, complete)."""
        found = self.stage_runs(fold_run_id).get(stage) or self._earlier_stage_run(fold_run_id, stage)
        if found is not None:
            run_id = found.info.run_id
            complete = found.data.tags.get(COMPLETE_TAG) == "1"
            if found.data.tags.get(PARENT_TAG) != fold_run_id:
                self.client.set_tag(run_id, PARENT_TAG, fold_run_id)
            if not complete:
                self.client.update_run(run_id, status="RUNNING")
            return run_id, complete
        fold = self.client.get_run(fold_run_id)
        name = f"{fold.data.tags.get(FOLD_TAG, fold.info.run_name)}/{stage}"
        run = self.client.create_run(self.experiment_id, run_name=name, tags={PARENT_TAG: fold_run_id, STAGE_TAG: stage, KIND_TAG: "stage"})
        return run.info.run_id, False

    def stage_runs(self, fold_run_id: str) -> dict[str, Any]:
        """stage name -> nested stage run of a fold's run."""
        return {r.data.tags[STAGE_TAG]: r for r in self.child_runs(fold_run_id) if r.data.tags.get(KIND_TAG) == "stage" and STAGE_TAG in r.data.tags}

    def _earlier_stage_run(self, fold_run_id: str, stage: str):
        """The run of ``stage`` under the latest unfinished earlier run of the same fold (same
        parent, same fold name), or None."""
        tags = self.client.get_run(fold_run_id).data.tags
        parent, fold = tags.get(PARENT_TAG), tags.get(FOLD_TAG)
        if not parent or fold is None:
            return None
        earlier = [r for r in self.child_runs(parent) if r.info.run_id != fold_run_id and r.data.tags.get(FOLD_TAG) == fold
                   and r.data.tags.get(KIND_TAG) == "fold" and r.data.tags.get(COMPLETE_TAG) != "1"]
        for r in sorted(earlier, key=lambda r: r.info.start_time, reverse=True):
            run = self.stage_runs(r.info.run_id).get(stage)
            if run is not None:
                return run
        return None

    def close_interrupted(self, parent_id: str, fold: str, replaced_by: str) -> list[str]:
        """Earlier runs of ``fold`` under ``parent_id`` left RUNNING (a SIGKILL ends a process before it
        can mark its runs) are set KILLED, tagged as replaced by the resumed run ``replaced_by``; their
        ids. Their stage runs are taken over by the resumed fold (``stage_run``)."""
        stale = [r for r in self.child_runs(parent_id) if r.info.run_id != replaced_by and r.data.tags.get(FOLD_TAG) == fold
                 and r.data.tags.get(KIND_TAG) == "fold" and r.data.tags.get(COMPLETE_TAG) != "1" and r.info.status == "RUNNING"]
        for r in stale:
            self.client.set_tag(r.info.run_id, STOPPED_TAG, f"interrupted; resumed in run {replaced_by}")
            self.client.set_terminated(r.info.run_id, status="KILLED")
        return [r.info.run_id for r in stale]

    def complete(self, run_id: str) -> None:
        self.client.set_tag(run_id, COMPLETE_TAG, "1")
        self.client.set_terminated(run_id, status="FINISHED")

    def fail(self, run_id: str, stopped: str | None = None) -> None:
        """FAILED; or, with ``stopped`` (why it was stopped on purpose: a pruned trial), KILLED and tagged so."""
        if stopped:
            self.client.set_tag(run_id, STOPPED_TAG, stopped[:4000])
        self.client.set_terminated(run_id, status="KILLED" if stopped else "FAILED")

    # -- logging ------------------------------------------------------------------------------
    def log_params(self, run_id: str, params: dict[str, Any]) -> None:
        existing = self.client.get_run(run_id).data.params
        items = [Param(k, _short(redact_credentials(v))) for k, v in flatten(params).items() if k not in existing]
        for i in range(0, len(items), 100):
            self.client.log_batch(run_id, params=items[i : i + 100])

    def log_metrics(self, run_id: str, metrics: dict[str, float], step: int = 0) -> None:
        ts = get_current_time_millis()
        items = [Metric(k, float(v), ts, step) for k, v in metrics.items() if v is not None and v == v]
        for i in range(0, len(items), 1000):
            self.client.log_batch(run_id, metrics=items[i : i + 1000])

    def set_tags(self, run_id: str, tags: dict[str, str]) -> None:
        self.client.log_batch(run_id, tags=[RunTag(k, redact_credentials(str(v))) for k, v in tags.items()])

    def log_artifacts(self, run_id: str, paths: Iterable[str | Path], artifact_path: str | None = None, exclude: Path | None = None) -> None:
        """Files and folders (a folder's contents at ``artifact_path``); ``exclude``, a file inside a
        folder, is left out (the folder's other entries are logged one by one)."""
        for p in paths:
            p = Path(p)
            if p.is_dir() and exclude is not None and p.resolve() in exclude.resolve().parents:
                for child in sorted(p.iterdir()):
                    if child.resolve() != exclude.resolve():
                        sub = child.name if artifact_path is None else f"{artifact_path}/{child.name}"
                        self.log_artifacts(run_id, [child], sub if child.is_dir() else artifact_path, exclude)
            elif p.is_dir():
                self.client.log_artifacts(run_id, str(p), artifact_path)
            elif p.exists():
                self.client.log_artifact(run_id, str(p), artifact_path)

    def log_dict(self, run_id: str, data: Any, name: str) -> None:
        self.client.log_dict(run_id, redact_credentials(data), name)


# -- queries of completed runs (what the tables of every family read) -------------------------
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
    tracker = Tracker(cfg.tracking.uri, cfg.tracking.experiment, cfg.tracking.get("artifact_location"))
    names = list(cfg.tables.experiments) if cfg.tables.get("experiments") else None
    size = str(cfg.size) if cfg.get("size") is not None else None
    parents = latest_parent_runs(tracker, names, size=size)
    if not parents:
        others = other_sizes(tracker, names, size) if size is not None else {}
        if others:
            sizes = sorted({s for v in others.values() for s in v})
            raise RuntimeError(f"no completed experiment run of size '{size}' in mlflow experiment '{cfg.tracking.experiment}' at "
                               f"{cfg.tracking.uri}; there are runs of size {', '.join(sizes)} ({', '.join(sorted(others))}): "
                               f"give size={sizes[0]} for their tables, or train at size={size}")
        raise RuntimeError(f"no completed experiment runs in mlflow experiment '{cfg.tracking.experiment}' at {cfg.tracking.uri}; run train.py first")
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


def fold_results(exp: ExperimentRuns) -> list[tuple[str, dict[str, float]]]:
    """(fold name, metrics) of every completed fold run of ``exp``."""
    return [(c.data.tags.get("surgforce.fold", c.info.run_name), dict(c.data.metrics)) for c in exp.folds]


def joined_fold_results(host: ExperimentRuns, guests: list[ExperimentRuns]) -> list[tuple[str, dict[str, float]]]:
    """The host's (fold, metrics) with the metrics of each guest's run of the same fold added: one
    experiment split into parts that train side by side (the same protocol and folds, other stages;
    ``dataset.report_joined``). The fold's own facts (frame counts) must agree and its convergence
    counts add up; a fold a guest lacks, or a method metric two parts both report, is an error."""
    out = fold_results(host)
    for guest in guests:
        theirs = dict(fold_results(guest))
        missing = [f for f, _ in out if f not in theirs]
        if missing:
            raise ValueError(f"experiment {guest.name} (joined to {host.name}) has no completed fold {missing[:3]}: run it to the end")
        for fold, metrics in out:
            other = theirs[fold]
            common = set(metrics) & set(other) - {"epoch"}
            counts = {k for k in common if k.startswith("convergence.n_")}     # per-stage counts of the fold: summed
            clash = sorted(k for k in common - counts if not (metrics[k] == other[k] or (metrics[k] != metrics[k] and other[k] != other[k])))
            if clash:
                raise ValueError(f"experiments {host.name} and {guest.name} both report {clash[:3]} in fold {fold} with other "
                                 "values: joined parts must run different stages on the same data")
            metrics.update({k: metrics[k] + other[k] for k in counts})
            metrics.update({k: v for k, v in other.items() if k not in metrics})
    return out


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


PROVENANCE_DIR = "provenance"   # beside the report folders: the run ids and commits a folder's tables came from


def provenance_path(out_dir: str | Path) -> Path:
    """``<reports>/provenance/<folder>.md`` for the report folder ``<reports>/<folder>``: outside every
    DVC output, so the run ids and the commit (new on every rerun, in every checkout) never change a
    hashed file, and a fresh-clone ``dvc repro`` leaves ``dvc.lock`` as it was."""
    out_dir = Path(out_dir)
    return out_dir.parent / PROVENANCE_DIR / f"{out_dir.name}.md"


def provenance_note(experiments: list[ExperimentRuns], out_dir: str | Path) -> str:
    """A table footnote's sentence: the data size of the runs and where their run ids and commit are
    listed (``provenance_path``; kept out of the table so a rerun writes the same bytes)."""
    if not experiments:
        return ""
    sizes = sorted({str(e.parent.data.tags.get(SIZE_TAG, "?")) for e in experiments})
    path = provenance_path(out_dir)
    return (f"Size {', '.join(sizes)}; the runs' ids, commit and config hashes: {path.parent.name}/{path.name} "
            "beside this folder (and the mlflow store).")


def write_provenance(experiments: list[ExperimentRuns], out_dir: str | Path) -> Path:
    """``provenance_path(out_dir)``: the runs a folder's tables were built from (experiment, run id,
    size, commit, config hash, completed folds)."""
    import pandas as pd

    from datasets.store.writer import atomic_write_text

    rows = [{"experiment": e.name, "run id": e.parent.info.run_id, "size": e.parent.data.tags.get(SIZE_TAG, "?"),
             "commit": e.parent.data.tags.get(COMMIT_TAG, "?"), "config hash": e.parent.data.tags.get(HASH_TAG, "?"),
             "folds": len(e.folds)} for e in experiments]
    path = provenance_path(out_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = (f"### The runs the tables of {Path(out_dir).name}/ were built from\n\n"
            + (pd.DataFrame(rows).to_markdown(index=False) if rows else "(none)") + "\n")
    atomic_write_text(path, text)
    return path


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


@contextmanager
def _sqlite_lock(uri: str) -> Iterator[None]:
    """Exclusive lock on ``<db>.lock`` beside a ``sqlite:///`` store; a no-op for other stores."""
    if not uri.startswith("sqlite:///"):
        yield
        return
    db = Path(uri[len("sqlite:///") :])
    db.parent.mkdir(parents=True, exist_ok=True)
    with open(db.with_name(db.name + ".lock"), "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _short(v: Any) -> str:
    s = json.dumps(v) if isinstance(v, (list, dict)) else str(v)
    return s if len(s) <= 6000 else s[:5997] + "..."


def chosen_experiment(cfg) -> str | None:
    """The experiment named by ``name=<experiment>`` on evaluate.py's command line (None: evaluate's
    own default name '<dataset>_<mode>', i.e. the ``tables.experiments`` list)."""
    name = str(cfg.get("name") or "")
    return None if not name or name == f"{cfg.dataset.name}_{cfg.get('mode', 'tables')}" else name


def named_experiment(cfg):
    """(``cfg``, None) for evaluate's default name; for ``name=<experiment>`` (any name, by its
    ``surgforce.experiment`` tag) ``cfg`` with ``tables.experiments=[<experiment>]`` and the name, or a
    ValueError listing the completed experiments when mlflow has no completed run of it (the
    families' ``mode=tables``)."""
    only = chosen_experiment(cfg)
    if only is None:
        return cfg, None
    tracker = Tracker(cfg.tracking.uri, cfg.tracking.experiment, cfg.tracking.get("artifact_location"))
    known = sorted(latest_parent_runs(tracker, None))
    if only not in known:
        raise ValueError(f"no completed experiment '{only}' in mlflow experiment '{cfg.tracking.experiment}' at {cfg.tracking.uri}; "
                         f"completed: {', '.join(known) or '(none)'}")
    return OmegaConf.merge(cfg, {"tables": {"experiments": [only]}}), only
