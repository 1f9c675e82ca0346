"""The mlflow client of a run: one parent run per experiment, one nested run per fold and, for a fold of
several stages, one nested run per stage under the fold's run; batched logging; the tags that mark them.

Nesting uses the ``mlflow.parentRunId`` tag (what the UI reads), so Lightning's ``MLFlowLogger``
can write a fold's (and a stage's) training curves into the nested run by its id. A parent run is
found again by the hash of its resolved config, which makes an interrupted experiment resumable:
folds tagged complete are skipped (an interrupted fold runs again in a new fold run, the failed one
kept), and the stage runs of the interrupted attempt move under the new fold run (not duplicated).
``tracker_from_config`` is the one place a run builds its tracker.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import mlflow
from mlflow.entities import Metric, Param, RunTag
from mlflow.exceptions import MlflowException
from mlflow.tracking import MlflowClient
from mlflow.utils.time import get_current_time_millis
from omegaconf import DictConfig

from pipelines.tracking.credentials import redact_credentials
from pipelines.tracking.sqlite_lock import sqlite_lock

PARENT_TAG = "mlflow.parentRunId"
HASH_TAG = "surgforce.config_hash"
SIZE_TAG = "surgforce.size"              # a parent run: the data size it ran at (tables select their size)
COMMIT_TAG = "surgforce.commit"          # a parent run: the git commit of the code (``-dirty`` with uncommitted changes)
FOLD_TAG = "surgforce.fold"
COMPLETE_TAG = "surgforce.complete"
KIND_TAG = "surgforce.kind"
STAGE_TAG = "surgforce.stage"
SKIPPED_TAG = "surgforce.skipped"      # a fold run the family could not run (a fold the data cannot form): why
STUDY_TAG = "surgforce.study"            # a study run (kind 'study') and its trials' parent runs: the study's name
STORAGE_TAG = "surgforce.study_storage"  # a study run: its optuna storage URL
STOPPED_TAG = "surgforce.pruned"         # a run stopped on purpose (a pruned trial): why; its status is KILLED

log = logging.getLogger(__name__)


def git_commit() -> str:
    """The code's git commit (``<sha>-dirty`` with uncommitted changes to tracked files), 'unknown'
    outside a git checkout: tagged on parent runs, so a table names the code that made it."""
    import subprocess

    root = Path(__file__).resolve().parents[2]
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

class Tracker:
    """Thin layer over ``MlflowClient`` with batched metric / param logging."""

    def __init__(self, tracking_uri: str, experiment: str, artifact_location: str | None = None) -> None:
        self.uri = tracking_uri
        mlflow.set_tracking_uri(tracking_uri)
        # Parallel jobs (joblib launcher, DDP ranks) may open a new SQLite store at the same time:
        # creating its schema and the experiment happens under a file lock.
        with sqlite_lock(tracking_uri):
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



def tracker_from_config(cfg: DictConfig) -> Tracker:
    """The tracker of ``cfg.tracking`` (its URI, mlflow experiment and artifact location)."""
    return Tracker(cfg.tracking.uri, cfg.tracking.experiment, cfg.tracking.get("artifact_location"))


def _short(v: Any) -> str:
    s = json.dumps(v) if isinstance(v, (list, dict)) else str(v)
    return s if len(s) <= 6000 else s[:5997] + "..."
