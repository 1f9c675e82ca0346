"""Scale-out engines that can be exercised on one machine: a joblib multirun, DDP with gloo on two
CPU processes, a real mlflow tracking server on loopback."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request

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


def test_joblib_multirun_two_parallel_jobs(tmp_path):
    run(["-m", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2", "model=scleral/threshold,scleral/kalman", f"hydra.sweep.dir={tmp_path}/multirun"], tmp_path)
    names = sorted(r.data.tags["surgforce.experiment"] for r in parents(f"sqlite:///{tmp_path}/mlflow.db"))
    assert names == ["scleral_kalman_h500", "scleral_threshold_h500"]


def test_ddp_gloo_two_cpu_processes(tmp_path):
    run(["experiment=scleral_lstm_h500", "trainer=ddp_cpu", "trainer.max_epochs=1", f"hydra.run.dir={tmp_path}/out"], tmp_path)
    (run_,) = parents(f"sqlite:///{tmp_path}/mlflow.db")
    assert "beta.mean" in run_.data.metrics
    assert (tmp_path / "checkpoints/scleral_lstm_h500/holdout/best.ckpt").exists()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_mlflow_tracking_server_on_loopback(tmp_path):
    port = free_port()
    mlflow_bin = os.path.join(os.path.dirname(sys.executable), "mlflow")
    server = subprocess.Popen(
        [mlflow_bin, "server", "--backend-store-uri", f"sqlite:///{tmp_path}/server.db", "--host", "127.0.0.1", "--port", str(port),
         "--artifacts-destination", str(tmp_path / "server-artifacts"), "--workers", "1"],
        cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.time() + 90
        while True:
            try:
                with urllib.request.urlopen(url + "/health", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                if time.time() > deadline or server.poll() is not None:
                    raise AssertionError("mlflow server did not start") from None
                time.sleep(0.5)
        run(["model=scleral/threshold", "tracking=server", f"hydra.run.dir={tmp_path}/out"], tmp_path, uri=url)
        (run_,) = parents(url)
        assert "beta.mean" in run_.data.metrics
        client = MlflowClient(url)
        child = client.search_runs([run_.info.experiment_id], f"tags.`mlflow.parentRunId` = '{run_.info.run_id}'")[0]
        assert "predictions.csv" in {a.path for a in client.list_artifacts(child.info.run_id)}
    finally:
        server.terminate()
        server.wait(timeout=30)
