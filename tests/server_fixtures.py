"""Fixtures that start servers on loopback and always stop them: the team tracking server
(PostgreSQL + ``mlflow server`` through ``python -m ops.tracking_server``) and a local Ray
cluster (``ray start --head --block``). Import the fixture by name in a test module:

    from tests.server_fixtures import tracking_server  # noqa: F401
"""

from __future__ import annotations

import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from ops.tracking_server import Layout, PostgresMissing, free_port, postgres_bindir, stop_process_group, wait_healthy

ROOT = Path(__file__).resolve().parents[1]
START_TIMEOUT_S = 180     # the first start creates mlflow's schema in PostgreSQL (tens of seconds on 2 busy cores)
STOP_TIMEOUT_S = 90
RAY_STOP_S = 5


@dataclass(frozen=True)
class TrackingServer:
    """A running server: its URL and the folder of its database, artifacts and logs."""

    url: str
    layout: Layout

    def logs(self) -> str:
        """The tail of both servers' logs (for assertion messages)."""
        out = []
        for p in (self.layout.mlflow_log, self.layout.pg_log):
            if p.exists():
                out.append(f"--- {p.name}\n{p.read_text(errors='replace')[-3000:]}")
        return "\n".join(out)


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT))


def _public_tmpdir(prefix: str) -> Path:
    """A fresh folder in the system temp dir that other users can traverse (pytest's tmp_path is
    mode 0700 under root, which the ``postgres`` user cannot enter)."""
    d = Path(tempfile.mkdtemp(prefix=prefix))
    os.chmod(d, 0o755)
    return d


@pytest.fixture(scope="module")
def tracking_server():
    """PostgreSQL (backend store) + mlflow server (served artifacts) on free loopback ports;
    a test fails with the install hint when PostgreSQL is missing."""
    try:
        postgres_bindir()
    except PostgresMissing as exc:
        pytest.fail(str(exc), pytrace=False)
    root = _public_tmpdir("surgforce-server-")
    layout = Layout(root / "server")
    port = free_port()
    cmd = [sys.executable, "-m", "ops.tracking_server", "--data", str(layout.root), "--port", str(port), "--pg-port", str(free_port()),
           "--workers", "2"]
    log = open(root / "serve.log", "wb")
    proc = subprocess.Popen(cmd, cwd=ROOT, env=_env(), stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    server = TrackingServer(f"http://127.0.0.1:{port}", layout)
    try:
        try:
            wait_healthy(server.url, START_TIMEOUT_S, proc)
        except (RuntimeError, TimeoutError) as exc:
            pytest.fail(f"{exc}\n{(root / 'serve.log').read_text(errors='replace')[-3000:]}\n{server.logs()}", pytrace=False)
        yield server
    finally:
        subprocess.run([sys.executable, "-m", "ops.tracking_server", "--data", str(layout.root), "--stop"], cwd=ROOT, env=_env(),
                       capture_output=True, timeout=STOP_TIMEOUT_S)
        if proc.poll() is None:
            stop_process_group(proc.pid)
        proc.wait(timeout=STOP_TIMEOUT_S)
        log.close()
        shutil.rmtree(root, ignore_errors=True)


@dataclass(frozen=True)
class RayCluster:
    """A running local Ray cluster: what a driver needs in its environment to join it (the
    address and the cluster's authentication token)."""

    address: str
    token: str

    def env(self) -> dict[str, str]:
        # RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0: Ray's single-machine mode, in which it keeps 127.0.0.1 as
        # the node's address (it otherwise replaces loopback by the host's address and listens on it)
        return {"RAY_ADDRESS": self.address, "RAY_AUTH_TOKEN": self.token, "RAY_USAGE_STATS_ENABLED": "0",
                "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}


@pytest.fixture(scope="module")
def ray_cluster():
    """A one-node Ray cluster on 127.0.0.1 (2 CPUs, 80 MB object store, no dashboard), started with
    ``ray start --head --block`` in its own process group, so stopping that group stops the cluster
    (no ``ray stop``, which would end every Ray process of this user). Ray 2.61 turns token
    authentication on by default: the cluster gets a fresh random token (``RAY_AUTH_TOKEN``). In
    single-machine mode (``RayCluster.env``) every Ray process binds and connects on loopback only."""
    ray_bin = Path(sys.executable).with_name("ray")
    if not ray_bin.exists():
        pytest.fail(f"{ray_bin} not found: install the pinned requirements (ray)", pytrace=False)
    tmp = Path(tempfile.mkdtemp(prefix="ray-"))   # short: Ray's unix socket paths must stay under 107 bytes
    port = free_port()
    cmd = [str(ray_bin), "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2", "--num-gpus=0",
           "--include-dashboard=false", "--object-store-memory=80000000", f"--temp-dir={tmp}", "--disable-usage-stats"]
    log = open(tmp / "ray-start.log", "wb")
    cluster = RayCluster(f"127.0.0.1:{port}", secrets.token_hex(32))
    env = dict(_env(), **cluster.env())
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    address = cluster.address
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        status = [str(ray_bin), "status", f"--address={address}"]
        while subprocess.run(status, capture_output=True, env=env, timeout=60).returncode != 0:
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail(f"ray cluster did not start on {address}:\n{(tmp / 'ray-start.log').read_text(errors='replace')[-3000:]}",
                            pytrace=False)
            time.sleep(1)
        yield cluster
    finally:
        if proc.poll() is None:
            # --block: the head stops its raylet, GCS and workers; a throw-away test cluster need
            # not shut down gracefully (that takes ~30 s), so what is left after RAY_STOP_S is killed
            stop_process_group(proc.pid, timeout=RAY_STOP_S)
            proc.wait(timeout=STOP_TIMEOUT_S)
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)
