"""MLflow tracking, one module per job: ``client`` (the run tree a training writes, ``Tracker``,
``tracker_from_config``), ``queries`` (completed runs as the tables read them, ``results_table``),
``names`` (evaluate.py's ``name=`` choice), ``provenance`` (where a report folder came from),
``credentials`` (redaction), ``sqlite_lock`` (parallel jobs on one SQLite store). The names below
are re-exported for the callers that import them from ``pipelines.tracking``."""

from pipelines.tracking.client import (
    COMMIT_TAG,
    COMPLETE_TAG,
    FOLD_TAG,
    HASH_TAG,
    KIND_TAG,
    PARENT_TAG,
    SIZE_TAG,
    SKIPPED_TAG,
    STAGE_TAG,
    STOPPED_TAG,
    STORAGE_TAG,
    STUDY_TAG,
    Tracker,
    config_hash,
    flatten,
    git_commit,
    tracker_from_config,
)
from pipelines.tracking.credentials import redact_credentials
from pipelines.tracking.names import chosen_experiment, named_experiment
from pipelines.tracking.provenance import PROVENANCE_DIR, provenance_note, provenance_path, write_provenance
from pipelines.tracking.queries import (
    ExperimentRuns,
    completed_children,
    completed_experiment_runs,
    completed_experiments,
    experiment_metrics,
    fold_metrics,
    fold_runs,
    joined_experiments,
    joined_fold_metrics,
    latest_parent_runs,
    other_sizes,
    results_table,
)

__all__ = [
    "COMMIT_TAG", "COMPLETE_TAG", "FOLD_TAG", "HASH_TAG", "KIND_TAG", "PARENT_TAG", "PROVENANCE_DIR", "SIZE_TAG", "SKIPPED_TAG", "STAGE_TAG",
    "STOPPED_TAG", "STORAGE_TAG", "STUDY_TAG", "ExperimentRuns", "Tracker", "chosen_experiment", "completed_children",
    "completed_experiment_runs", "completed_experiments", "config_hash", "experiment_metrics", "flatten", "fold_metrics", "fold_runs",
    "git_commit", "joined_experiments", "joined_fold_metrics", "latest_parent_runs", "named_experiment", "other_sizes", "provenance_note",
    "provenance_path", "redact_credentials", "results_table", "tracker_from_config", "write_provenance",
]
