"""One family's DVC chain (scleral: simulate -> train@scleral -> replay; its tables and the other families'
stages have the same shape and are left out for time) at the smoke size in a temporary git repository
made from this checkout, ``params.yaml``'s ``train_jobs.scleral`` cut to the two networks the replay reads
(the other experiments of the list are the same command on other names): `dvc repro replay` builds it and a
second run does nothing; `dvc push` to a local-directory remote, then a fresh clone's
`dvc pull` + `dvc repro` reruns nothing; `dvc exp run -S` changes a parameter and `dvc exp show` lists
the experiment's metrics."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT

pytestmark = pytest.mark.slow

GIT_ID = {"GIT_AUTHOR_NAME": "ci", "GIT_AUTHOR_EMAIL": "ci@localhost", "GIT_COMMITTER_NAME": "ci", "GIT_COMMITTER_EMAIL": "ci@localhost"}


CHAIN = ["replay"]   # the target: the scleral closed-loop replay and every stage upstream of it
STAGES = ("simulate", "train@scleral", "replay")
CHAIN_METRICS = ["reports/metrics/headline/scleral_replay.json", "reports/metrics/headline/scleral/scleral_lstm_h500.json"]
KEPT = ["scleral_lstm_h500", "scleral_lstm_h250"]   # the scleral experiments the replay reads


def keep_scleral_jobs(params: dict, kept: list[str] = KEPT) -> dict:
    """``params`` with ``train_jobs.scleral`` cut to ``kept`` (the one experiment list: dvc.yaml's train
    stage trains what it names)."""
    jobs = [e for j in params["train_jobs"]["scleral"] for e in j.split(",")]
    assert set(kept) <= set(jobs), jobs
    return {**params, "train_jobs": {**params["train_jobs"], "scleral": list(kept)}}


def repo_files() -> list[str]:
    """The checkout's files without the second pipeline (studies/: heavier studies, not the default chain
    this test replays; its lock names default-size outputs that a smoke-size scratch repository never has)."""
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [f for f in out.stdout.splitlines() if (ROOT / f).is_file() and not f.startswith("studies/")]


def sh(args: list[str], cwd: Path, env: dict, timeout: int = 600) -> subprocess.CompletedProcess:
    proc = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(args)}\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    return proc


def test_dvc_repro_push_pull_and_experiments(tmp_path):
    repo = tmp_path / "repo"
    for f in repo_files():
        (repo / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, repo / f)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params.update(size="smoke", replay_reps=1, replay_users="U1", train_overrides="trainer.max_epochs=1")
    (repo / "params.yaml").write_text(yaml.safe_dump(keep_scleral_jobs(params), sort_keys=False))
    (repo / "dvc.lock").unlink(missing_ok=True)
    venv_bin = Path(os.environ.get("VIRTUAL_ENV", ROOT / ".venv")) / "bin"
    env = dict(os.environ, PATH=f"{venv_bin}:{os.environ['PATH']}", PYTHONPATH=str(repo), **GIT_ID)
    dvc = str(venv_bin / "dvc")
    sh(["git", "init", "-q", "-b", "main"], repo, env)
    sh(["git", "add", "-A"], repo, env)
    sh(["git", "commit", "-q", "-m", "chain at the smoke size"], repo, env)

    first = sh([dvc, "repro", *CHAIN], repo, env, timeout=1200)
    assert "Running stage" in first.stdout
    assert (repo / "reports/scleral_replay/table1_alpha.md").exists()
    assert sorted(p.name for p in (repo / "checkpoints/scleral").iterdir()) == sorted(KEPT)   # what train_jobs names
    assert (repo / "checkpoints/scleral/scleral_lstm_h500/holdout/best.ckpt").exists()
    assert "beta.mean" in json.loads((repo / "reports/metrics/scleral/scleral_lstm_h500.json").read_text())
    ran_first = {line.split("'")[1] for line in first.stdout.splitlines() if line.startswith("Running stage")}
    assert ran_first == set(STAGES), ran_first
    second = sh([dvc, "repro", *CHAIN], repo, env)
    assert "Running stage" not in second.stdout, second.stdout
    assert "up to date" in sh([dvc, "status", *CHAIN, "--with-deps"], repo, env).stdout

    # A team shares the outputs through a remote: a fresh clone pulls them and has nothing to rerun.
    remote = tmp_path / "remote"
    sh([dvc, "remote", "add", "-d", "team", str(remote)], repo, env)
    sh(["git", "add", "dvc.lock", ".dvc/config"], repo, env)
    sh(["git", "commit", "-q", "-m", "lock and remote"], repo, env)
    sh([dvc, "push", *CHAIN, "--with-deps"], repo, env)
    assert any(remote.rglob("*")), "dvc push wrote nothing to the remote"
    clone = tmp_path / "clone"
    sh(["git", "clone", "-q", str(repo), str(clone)], tmp_path, env)
    env_clone = dict(env, PYTHONPATH=str(clone))
    sh([dvc, "pull", *CHAIN, "--with-deps"], clone, env_clone)
    assert (clone / "checkpoints/scleral/scleral_lstm_h500/holdout/best.ckpt").exists()
    assert (clone / "reports/metrics/scleral/scleral_lstm_h500.json").read_text() == (repo / "reports/metrics/scleral/scleral_lstm_h500.json").read_text()
    pulled = sh([dvc, "repro", *CHAIN], clone, env_clone)
    assert "Running stage" not in pulled.stdout, pulled.stdout
    assert "up to date" in sh([dvc, "status", *CHAIN, "--with-deps"], clone, env_clone).stdout

    # An experiment on the chain: one parameter changed, only its stages rerun, its metrics listed.
    exp = sh([dvc, "exp", "run", *CHAIN, "-S", "replay_reps=2", "--name", "reps2"], repo, env, timeout=900)
    ran = {line.split("'")[1] for line in exp.stdout.splitlines() if line.startswith("Running stage")}
    assert "replay" in ran and not any(s.startswith(("simulate", "train")) for s in ran), ran
    shown = json.loads(sh([dvc, "exp", "show", "--json"], repo, env).stdout)
    rows = {rev["name"]: rev for baseline in shown for exp_ in (baseline.get("experiments") or []) for rev in exp_["revs"]}
    assert "reps2" in rows, list(rows)
    data = rows["reps2"]["data"]
    assert data["params"]["params.yaml"]["data"]["replay_reps"] == 2
    replay = data["metrics"]["reports/metrics/headline/scleral_replay.json"]["data"]
    assert replay, "dvc exp show lists no replay metrics for the experiment"
    # DVC's metrics are the headline files (at most 20 finite values each, those of the full files), so
    # `dvc metrics diff` fits a terminal; the per-cell values stay in the full files (plain outputs)
    stages = yaml.safe_load((repo / "dvc.yaml").read_text())["stages"]
    declared = [m for st in stages.values() for m in (st.get("do") or st).get("metrics", [])]
    assert declared and all(m.startswith("reports/metrics/headline/") for m in declared), declared
    heads = sorted((repo / "reports/metrics/headline/scleral").glob("*.json")) + [repo / "reports/metrics/headline/scleral_replay.json"]
    assert [h.stem for h in heads[:-1]] == sorted(KEPT)
    for h in heads:
        head = json.loads(h.read_text())
        full = json.loads(Path(str(h).replace("/headline/", "/")).read_text())
        assert 0 < len(head) <= 20 and all(full[k] == v for k, v in head.items()), h
        assert len(full) >= len(head)
    diff = sh([dvc, "metrics", "diff", "--targets", *CHAIN_METRICS], repo, env).stdout.splitlines()   # the experiment's workspace against HEAD
    assert any("headline/scleral_replay.json" in ln for ln in diff), diff
    assert max(map(len, diff)) < 160, diff
