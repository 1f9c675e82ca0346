"""Scale-out engines that can be exercised on one machine: a parallel joblib sweep whose jobs keep
their own files and runs, DDP with gloo on two CPU processes (the Ray / submitit / torchrun
launchers: tests/pipelines/test_launchers.py; the PostgreSQL tracking server: tests/ops/test_tracking_server.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from mlflow.tracking import MlflowClient

from tests.conftest import ROOT

pytestmark = pytest.mark.slow


def run(args, tmp, uri=None, timeout=600):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    uri = uri or f"sqlite:///{tmp}/mlflow.db"
    cmd = [sys.executable, "train.py", *args, "size=smoke", "trainer.enable_progress_bar=false", f"paths.root={tmp}", f"tracking.uri={uri}"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def parents(uri):
    client = MlflowClient(uri)
    exp = client.get_experiment_by_name("surgforce-scleral")
    return client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent' and tags.`surgforce.complete` = '1'")


def test_sweep_jobs_of_one_experiment_keep_their_own_files_and_runs(tmp_path):
    """Two parallel joblib jobs of one experiment (the issue's sweep): each job has its own
    checkpoints, reports, metrics file and named mlflow parent run (paths.run_key =
    <name>/<overrides>); a single run keeps the DVC chain's paths (checkpoints/<family>/<name>/)."""
    run(["-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "experiment=scleral_lstm_h500", "model.lr=1e-3,3e-4",
         "trainer.max_epochs=1", f"hydra.sweep.dir={tmp_path}/multirun"], tmp_path)
    runs = {r.data.tags["surgforce.run_key"]: r for r in parents(f"sqlite:///{tmp_path}/mlflow.db")}
    keys = sorted(runs)
    assert sorted(r.info.run_name for r in runs.values()) == [f"lr {v}, size smoke, max_epochs 1 | scleral_lstm_h500" for v in ("0.0003", "0.001")]
    assert len(keys) == 2 and all(k.startswith("scleral_lstm_h500/experiment=scleral_lstm_h500,model.lr=") for k in keys), keys
    assert all(k.endswith(",size=smoke,trainer.max_epochs=1") and "paths.root" not in k for k in keys), keys
    assert {runs[k].data.tags["surgforce.experiment"] for k in keys} == {"scleral_lstm_h500"}
    assert {runs[k].data.params["model.lr"] for k in keys} == {"0.001", "0.0003"}
    metrics = []
    for k in keys:
        assert (tmp_path / "checkpoints" / "scleral" / k / "holdout" / "best.ckpt").exists(), k
        assert (tmp_path / "reports" / "scleral" / k / "folds_table.md").exists(), k
        metrics.append((tmp_path / "reports" / "metrics" / "scleral" / f"{k}.json").read_text())
        client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
        folds = client.search_runs([runs[k].info.experiment_id], f"tags.`mlflow.parentRunId` = '{runs[k].info.run_id}'")
        assert [f.info.status for f in folds] == ["FINISHED"], k
    assert metrics[0] != metrics[1]          # two trainings, two results: neither job overwrote the other
    assert not (tmp_path / "checkpoints" / "scleral" / "scleral_lstm_h500" / "holdout").exists()
    run(["experiment=scleral_lstm_h500", "trainer.max_epochs=1", f"hydra.run.dir={tmp_path}/single"], tmp_path)
    assert (tmp_path / "checkpoints" / "scleral" / "scleral_lstm_h500" / "holdout" / "best.ckpt").exists()
    assert (tmp_path / "reports" / "metrics" / "scleral" / "scleral_lstm_h500.json").exists()


def test_ddp_gloo_two_cpu_processes(tmp_path):
    """Two processes train the fold together, each on half the windows in batches of 500: the epoch
    has half the steps of one process's (a loader whose batches DDP dropped took one window a step).
    The spawned processes' convergence record reaches the fold (its folder and its mlflow run)."""
    run(["experiment=scleral_lstm_h500", "trainer=ddp_cpu", "trainer.max_epochs=1", f"hydra.run.dir={tmp_path}/out"], tmp_path)
    uri = f"sqlite:///{tmp_path}/mlflow.db"
    (run_,) = parents(uri)
    assert "beta.mean" in run_.data.metrics
    assert (tmp_path / "checkpoints/scleral/scleral_lstm_h500/holdout/best.ckpt").exists()
    client = MlflowClient(uri)
    (fold,) = client.search_runs([run_.info.experiment_id], f"tags.`mlflow.parentRunId` = '{run_.info.run_id}'")
    steps = max(m.step for m in client.get_metric_history(fold.info.run_id, "train_loss")) + 1
    assert steps < 100, steps   # 7 (one process: 14 steps of 500 windows at the smoke size; one window a step: 3369)
    record = json.loads((tmp_path / "checkpoints/scleral/scleral_lstm_h500/holdout/convergence.json").read_text())
    assert record["last_step"] == steps and fold.data.metrics["convergence.last_step"] == steps, record
