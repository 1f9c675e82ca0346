"""The team tracking server (PostgreSQL backend store, served artifacts) under parallel load: a
joblib and a submitit-local 2-job sweep and a crashing job log to it at the same time; afterwards
every parent run, fold run, metric and artifact is there and the crashed job's runs are FAILED."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from ops.tracking_server import PostgresMissing, postgres_bindir
from tests.conftest import ROOT, compose_cfg
from tests.server_fixtures import tracking_server  # noqa: F401  (fixture)

pytestmark = pytest.mark.slow

JOB_TIMEOUT_S = 600
EXPERIMENT = "surgforce-scleral"


@pytest.fixture(scope="module")
def concurrent_jobs(tracking_server, tmp_path_factory):  # noqa: F811
    """Three train.py commands started together against the server: a joblib sweep (seed 0) and a
    submitit-local sweep (seed 1) of the threshold and Kalman baselines (4 parallel jobs), and an
    LSTM run whose Trainer cannot be built (a crash inside its fold). Returns (tmp, {name: (rc, log)})."""
    tmp = tmp_path_factory.mktemp("jobs")
    common = ["size=smoke", "trainer.enable_progress_bar=false", f"paths.root={tmp}", "tracking=server", f"tracking.uri={tracking_server.url}"]
    commands = {
        "joblib": ["-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "model=scleral/threshold,scleral/kalman", f"hydra.sweep.dir={tmp}/joblib"],
        "submitit": ["-m", "hydra/launcher=submitit_local", "seed=1", "model=scleral/threshold,scleral/kalman", f"hydra.sweep.dir={tmp}/submitit"],
        "crash": ["model=scleral/lstm", "+trainer.no_such_trainer_option=1", f"hydra.run.dir={tmp}/crash"],
    }
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")
    procs = {}
    for name, args in commands.items():
        log = open(tmp / f"{name}.log", "w")
        procs[name] = (subprocess.Popen([sys.executable, "train.py", *args, *common], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                                        start_new_session=True), log)
    results = {}
    try:
        for name, (proc, log) in procs.items():
            try:
                rc = proc.wait(timeout=JOB_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                rc = None
            log.close()
            results[name] = (rc, (tmp / f"{name}.log").read_text(errors="replace")[-4000:])
    finally:
        for proc, _ in procs.values():
            if proc.poll() is None:
                os.killpg(proc.pid, 9)
                proc.wait(timeout=30)
    return tmp, results


def _parents(client: MlflowClient) -> list:
    exp = client.get_experiment_by_name(EXPERIMENT)
    assert exp is not None, f"no mlflow experiment {EXPERIMENT} on the server"
    return client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'", max_results=100)


def _folds(client: MlflowClient, parent) -> list:
    return client.search_runs([parent.info.experiment_id], f"tags.`mlflow.parentRunId` = '{parent.info.run_id}'", max_results=100)


def _artifact_files(client: MlflowClient, run_id: str, path: str | None = None) -> set[str]:
    out = set()
    for a in client.list_artifacts(run_id, path):
        out |= _artifact_files(client, run_id, a.path) if a.is_dir else {a.path}
    return out


def test_parallel_sweeps_log_every_run_metric_and_artifact(tracking_server, concurrent_jobs):  # noqa: F811
    tmp, results = concurrent_jobs
    for name in ("joblib", "submitit"):
        rc, log = results[name]
        assert rc == 0, f"{name} sweep exited {rc}:\n{log}\n{tracking_server.logs()}"
    client = MlflowClient(tracking_server.url)
    done = [r for r in _parents(client) if r.data.tags.get("surgforce.complete") == "1"]
    got = sorted((r.data.tags["surgforce.experiment"], r.data.params["seed"]) for r in done)
    assert got == [("scleral_kalman_h500", "0"), ("scleral_kalman_h500", "1"), ("scleral_threshold_h500", "0"), ("scleral_threshold_h500", "1")]
    assert len({r.info.run_name for r in done}) == 4                     # the sweep jobs are told apart by name
    for parent in done:
        key = parent.data.tags["surgforce.run_key"]
        assert parent.info.status == "FINISHED", key
        # the parent's aggregate equals the job's own metrics file (written beside, not read from mlflow)
        local = json.loads((tmp / "reports" / "metrics" / "scleral" / f"{key}.json").read_text())
        assert parent.data.metrics["beta.mean"] == pytest.approx(local["beta.mean"], abs=1e-6), key
        assert {"config.json", "folds.json", "tables/folds_table.md"} <= _artifact_files(client, parent.info.run_id), key
        folds = _folds(client, parent)
        assert [f.info.status for f in folds] == ["FINISHED"] * len(folds) and folds, key
        for fold in folds:
            assert fold.data.tags.get("surgforce.complete") == "1" and "beta" in fold.data.metrics, key
            assert "predictions.csv" in _artifact_files(client, fold.info.run_id), key
            fold_name = fold.data.tags["surgforce.fold"]
            served = Path(client.download_artifacts(fold.info.run_id, "predictions.csv", str(tmp / "dl" / fold.info.run_id)))
            assert served.read_bytes() == (tmp / "reports" / "scleral" / key / fold_name / "predictions.csv").read_bytes(), key
            # the served store keeps the file under --artifacts-destination (clients never write there)
            stored = list(tracking_server.layout.artifacts.rglob(f"{fold.info.run_id}/artifacts/predictions.csv"))
            assert len(stored) == 1, (key, fold.info.run_id)


def test_crashed_job_runs_are_marked_failed(tracking_server, concurrent_jobs):  # noqa: F811
    _, results = concurrent_jobs
    rc, log = results["crash"]
    assert rc not in (0, None), log
    client = MlflowClient(tracking_server.url)
    (parent,) = [r for r in _parents(client) if r.data.tags["surgforce.experiment"] == "scleral_lstm_h500"]
    assert parent.info.status == "FAILED" and parent.data.tags.get("surgforce.complete") != "1"
    folds = _folds(client, parent)
    assert folds and all(f.info.status == "FAILED" for f in folds), [f.info.status for f in folds]


def test_server_tracking_config_uses_served_artifacts():
    cfg = compose_cfg("train", ["tracking=server", "tracking.uri=http://host:5000"])
    assert cfg.tracking.uri == "http://host:5000"
    assert cfg.tracking.artifact_location is None      # the server's --artifacts-destination, not a client path


def test_missing_postgres_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.setenv("SURGFORCE_PG_BIN", str(tmp_path))
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr("ops.tracking_server.glob.glob", lambda pattern: [])
    with pytest.raises(PostgresMissing, match="apt-get install -y postgresql"):
        postgres_bindir()
