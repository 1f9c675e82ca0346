"""A shared mlflow tracking server for a team: a PostgreSQL backend store and an artifact store
served by the server (``--artifacts-destination``), both under one folder.

    python -m ops.tracking_server --data .server                 # start; Ctrl-C / SIGTERM stops both
    python -m ops.tracking_server --data .server --stop          # stop what a start left running
    python train.py tracking=server tracking.uri=http://<host>:5000 ...

Layout of ``--data`` (created on first start):

    postgres/        the PostgreSQL cluster (``initdb``; owned by the ``postgres`` user when run as root,
                     since PostgreSQL refuses to run as root)
    socket/          its unix socket (only the cluster's owner may connect through it)
    artifacts/       the served artifact store (``mlflow-artifacts:/`` URIs resolve here)
    password         the ``mlflow`` database role's password (mode 0600; never on a command line)
    server.json      ports and the mlflow server's process id (what ``--stop`` reads)
    postgres.log, mlflow.log

PostgreSQL listens on 127.0.0.1 only and asks the ``mlflow`` role for its password (scram-sha-256);
the mlflow server is what a team reaches (``--host 0.0.0.0`` to serve the network; mlflow's
``--allowed-hosts`` then lists the names clients use). The binaries are found in
``$SURGFORCE_PG_BIN``, ``/usr/lib/postgresql/<version>/bin`` (Debian / Ubuntu) or ``PATH``.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

from core.files import atomic_write_text

DB_NAME = "mlflow"
DB_ROLE = "mlflow"
SUPERUSER = "postgres"
INSTALL_HINT = "install it with `apt-get install -y postgresql` (Debian / Ubuntu) or set SURGFORCE_PG_BIN to its bin folder"


class PostgresMissing(RuntimeError):
    """No PostgreSQL server binaries (``initdb``, ``pg_ctl``, ``postgres``) on this machine."""


def postgres_bindir() -> Path:
    """The folder holding ``initdb``, ``pg_ctl``, ``postgres`` and ``psql`` (newest Debian version
    first); a ``PostgresMissing`` error naming what was searched when there is none."""
    candidates = []
    if os.environ.get("SURGFORCE_PG_BIN"):
        candidates.append(Path(os.environ["SURGFORCE_PG_BIN"]))
    versions = sorted(glob.glob("/usr/lib/postgresql/*/bin"), key=lambda p: int(Path(p).parent.name) if Path(p).parent.name.isdigit() else 0)
    candidates += [Path(p) for p in reversed(versions)]
    on_path = shutil.which("postgres")
    if on_path:
        candidates.append(Path(on_path).resolve().parent)
    for d in candidates:
        if all((d / tool).is_file() for tool in ("initdb", "pg_ctl", "postgres", "psql")):
            return d
    searched = ", ".join(str(c) for c in candidates) or "$SURGFORCE_PG_BIN, /usr/lib/postgresql/*/bin, PATH"
    raise PostgresMissing(f"PostgreSQL server binaries (initdb, pg_ctl, postgres, psql) not found (searched {searched}); {INSTALL_HINT}")


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` now."""
    with socket.socket() as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


@dataclass(frozen=True)
class Layout:
    """The files of one server under its ``--data`` folder (see the module docstring)."""

    root: Path

    @property
    def pgdata(self) -> Path:
        return self.root / "postgres"

    @property
    def socket_dir(self) -> Path:
        return self.root / "socket"

    @property
    def artifacts(self) -> Path:
        return self.root / "artifacts"

    @property
    def password_file(self) -> Path:
        return self.root / "password"

    @property
    def state_file(self) -> Path:
        return self.root / "server.json"

    @property
    def pg_log(self) -> Path:
        return self.root / "postgres.log"

    @property
    def mlflow_log(self) -> Path:
        return self.root / "mlflow.log"

    def state(self) -> dict:
        return json.loads(self.state_file.read_text()) if self.state_file.exists() else {}

    def save_state(self, **values) -> None:
        atomic_write_text(self.state_file, json.dumps({**self.state(), **values}, indent=1))


def as_cluster_owner(cmd: list[str], owner: str = SUPERUSER) -> list[str]:
    """``cmd`` run as the cluster's owner: through ``runuser`` when we are root (PostgreSQL
    refuses root), unchanged otherwise (the cluster then belongs to the current user)."""
    return ["runuser", "-u", owner, "--", *cmd] if os.geteuid() == 0 else cmd


def _run(cmd: list[str], what: str, timeout: float = 120, input_text: str | None = None) -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, input=input_text)
    if proc.returncode != 0:
        raise RuntimeError(f"{what} failed (exit {proc.returncode}): {' '.join(cmd)}\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return proc.stdout


def init_cluster(layout: Layout, bindir: Path) -> None:
    """``initdb`` the cluster under ``layout.pgdata`` unless it exists; write the role password."""
    layout.root.mkdir(parents=True, exist_ok=True)
    for d in (layout.socket_dir, layout.artifacts):
        d.mkdir(exist_ok=True)
    if not layout.password_file.exists():
        fd = os.open(layout.password_file.with_suffix(".tmp"), os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(secrets.token_urlsafe(24))
        os.replace(layout.password_file.with_suffix(".tmp"), layout.password_file)
    if (layout.pgdata / "PG_VERSION").exists():
        return
    layout.pgdata.mkdir(exist_ok=True)
    if os.geteuid() == 0:
        for d in (layout.pgdata, layout.socket_dir):
            shutil.chown(d, SUPERUSER, SUPERUSER)
        os.chmod(layout.socket_dir, 0o700)
        reach = subprocess.run(as_cluster_owner(["test", "-w", str(layout.pgdata)]), capture_output=True)
        if reach.returncode != 0:
            raise RuntimeError(f"the '{SUPERUSER}' user cannot write {layout.pgdata}: every folder above --data must be "
                               f"searchable by it (e.g. not under a mode-0700 temporary folder)")
    _run(as_cluster_owner([str(bindir / "initdb"), "-D", str(layout.pgdata), "-U", SUPERUSER, "-E", "UTF8", "--auth-local=trust",
                           "--auth-host=scram-sha-256", "--no-instructions"]), f"initdb of {layout.pgdata}")


def postgres_running(layout: Layout, bindir: Path) -> bool:
    """Whether the cluster's postmaster is up (``pg_ctl status``)."""
    if not (layout.pgdata / "PG_VERSION").exists():
        return False
    return subprocess.run(as_cluster_owner([str(bindir / "pg_ctl"), "-D", str(layout.pgdata), "status"]), capture_output=True).returncode == 0


def start_postgres(layout: Layout, bindir: Path, port: int, timeout: float = 60) -> None:
    """Start the cluster on 127.0.0.1:``port`` (waits until it accepts connections)."""
    if postgres_running(layout, bindir):
        return
    if os.geteuid() == 0 and not layout.pg_log.exists():
        layout.pg_log.touch()
        shutil.chown(layout.pg_log, SUPERUSER, SUPERUSER)
    opts = f"-p {port} -k {layout.socket_dir} -c listen_addresses=127.0.0.1 -c unix_socket_permissions=0700"
    _run(as_cluster_owner([str(bindir / "pg_ctl"), "-D", str(layout.pgdata), "-l", str(layout.pg_log), "-w", "-t", str(int(timeout)),
                           "-o", opts, "start"]), f"starting PostgreSQL (log: {layout.pg_log})", timeout=timeout + 30)


def stop_postgres(layout: Layout, bindir: Path, timeout: float = 60) -> None:
    """Stop the cluster (fast shutdown: open sessions are rolled back) if it runs."""
    if postgres_running(layout, bindir):
        _run(as_cluster_owner([str(bindir / "pg_ctl"), "-D", str(layout.pgdata), "-m", "fast", "-w", "-t", str(int(timeout)), "stop"]),
             "stopping PostgreSQL", timeout=timeout + 30)


def ensure_database(layout: Layout, bindir: Path, port: int) -> None:
    """Create the ``mlflow`` role (with the password of ``layout.password_file``) and its database
    when missing. SQL goes through stdin, so the password is never on a command line."""
    psql = as_cluster_owner([str(bindir / "psql"), "-h", str(layout.socket_dir), "-p", str(port), "-U", SUPERUSER, "-d", "postgres",
                             "-v", "ON_ERROR_STOP=1", "-qtA", "-f", "-"])
    password = layout.password_file.read_text().strip()
    _run(psql, "creating the mlflow role", input_text=(
        f"SELECT 'CREATE ROLE {DB_ROLE} LOGIN' WHERE NOT EXISTS (SELECT 1 FROM pg_roles WHERE rolname = '{DB_ROLE}') \\gexec\n"
        f"ALTER ROLE {DB_ROLE} PASSWORD '{password}';\n"
        f"SELECT 'CREATE DATABASE {DB_NAME} OWNER {DB_ROLE}' WHERE NOT EXISTS (SELECT 1 FROM pg_database WHERE datname = '{DB_NAME}') \\gexec\n"))


def backend_store_uri(layout: Layout, port: int) -> str:
    """The SQLAlchemy URI of the backend store (holds the password: pass it by environment only).
    psycopg2 is named: SQLAlchemy 2.1's default PostgreSQL driver is psycopg 3, not installed."""
    return f"postgresql+psycopg2://{DB_ROLE}:{layout.password_file.read_text().strip()}@127.0.0.1:{port}/{DB_NAME}"


def start_mlflow(layout: Layout, pg_port: int, host: str, port: int, workers: int, extra: list[str]) -> subprocess.Popen:
    """The ``mlflow server`` process (its own process group, so stopping it stops its workers)."""
    mlflow_bin = Path(sys.executable).with_name("mlflow")
    cmd = [str(mlflow_bin) if mlflow_bin.exists() else "mlflow", "server", "--host", host, "--port", str(port), "--workers", str(workers),
           "--serve-artifacts", "--artifacts-destination", str(layout.artifacts.resolve()), *extra]
    env = dict(os.environ, MLFLOW_BACKEND_STORE_URI=backend_store_uri(layout, pg_port))
    log = open(layout.mlflow_log, "ab")
    try:
        return subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=layout.root, start_new_session=True)
    finally:
        log.close()


def wait_healthy(url: str, timeout: float, proc: subprocess.Popen | None = None) -> None:
    """Wait until ``<url>/health`` answers 200; an error when ``proc`` exits first or time runs out."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(url.rstrip("/") + "/health", timeout=2) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"mlflow server exited with status {proc.returncode} before {url} answered")
        if time.monotonic() > deadline:
            raise TimeoutError(f"mlflow server at {url} did not answer within {timeout:.0f} s")
        time.sleep(0.5)


def stop_process_group(pid: int, timeout: float = 10) -> None:
    """SIGTERM the process group led by ``pid``, SIGKILL after ``timeout`` seconds."""
    try:
        os.killpg(pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            os.killpg(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.2)
    try:
        os.killpg(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _alive_with(pid: int | None, word: bytes) -> bool:
    """Whether process ``pid`` runs and its command line holds ``word`` (not a recycled pid)."""
    try:
        return bool(pid) and word in Path(f"/proc/{int(pid)}/cmdline").read_bytes()
    except OSError:
        return False


def stop(layout: Layout, timeout: float = 60) -> None:
    """Stop a server started from ``layout``: SIGTERM its ``serve`` process (which stops mlflow and
    PostgreSQL), then stop whatever is left (a killed ``serve`` leaves both running)."""
    state = layout.state()
    pid = state.get("serve_pid")
    if _alive_with(pid, b"tracking_server"):
        os.kill(int(pid), signal.SIGTERM)
        deadline = time.monotonic() + timeout
        while _alive_with(pid, b"tracking_server") and time.monotonic() < deadline:
            time.sleep(0.2)
    if _alive_with(state.get("mlflow_pid"), b"mlflow"):
        stop_process_group(int(state["mlflow_pid"]))
    stop_postgres(layout, postgres_bindir())


def _interrupt(signum, frame) -> None:
    """SIGTERM handler: stop the way Ctrl-C does."""
    raise KeyboardInterrupt


def serve(layout: Layout, host: str, port: int, pg_port: int | None, workers: int, extra: list[str], timeout: float = 120) -> int:
    """Start PostgreSQL and the mlflow server; block until the server exits or SIGTERM / SIGINT,
    then stop both. Returns the server's exit status."""
    bindir = postgres_bindir()
    init_cluster(layout, bindir)
    pg_port = pg_port or layout.state().get("pg_port") or free_port()
    layout.save_state(pg_port=pg_port, host=host, port=port, serve_pid=os.getpid())
    start_postgres(layout, bindir, pg_port)
    proc = None
    try:
        ensure_database(layout, bindir, pg_port)
        proc = start_mlflow(layout, pg_port, host, port, workers, extra)
        layout.save_state(mlflow_pid=proc.pid)
        signal.signal(signal.SIGTERM, _interrupt)
        url = f"http://{'127.0.0.1' if host in ('0.0.0.0', '::') else host}:{port}"
        wait_healthy(url, timeout, proc)
        print(f"mlflow tracking server at {url} (PostgreSQL on 127.0.0.1:{pg_port}, artifacts in {layout.artifacts}); "
              f"python train.py tracking=server tracking.uri={url} ...", flush=True)
        return proc.wait()
    except KeyboardInterrupt:
        return 0
    finally:
        if proc is not None:
            stop_process_group(proc.pid)
        stop_postgres(layout, bindir)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m ops.tracking_server", description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", default=".server", help="folder of the database, artifacts and logs (default: .server)")
    parser.add_argument("--host", default="127.0.0.1", help="interface of the mlflow server (0.0.0.0: the whole network)")
    parser.add_argument("--port", type=int, default=5000, help="port of the mlflow server")
    parser.add_argument("--pg-port", type=int, default=None, help="PostgreSQL's loopback port (default: the last one used, else a free one)")
    parser.add_argument("--workers", type=int, default=2, help="mlflow server worker processes")
    parser.add_argument("--stop", action="store_true", help="stop a server started from --data")
    args, extra = parser.parse_known_args(argv)
    layout = Layout(Path(args.data).resolve())
    try:
        if args.stop:
            stop(layout)
            return 0
        return serve(layout, args.host, args.port, args.pg_port, args.workers, extra)
    except (PostgresMissing, RuntimeError, TimeoutError) as exc:
        print(f"tracking server ({layout.root}): {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
