"""`dvc repro` of the smoke size in a temporary copy of the repository; a second run does nothing."""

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


def repo_files() -> list[str]:
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [f for f in out.stdout.splitlines() if (ROOT / f).is_file()]


def test_dvc_repro_smoke(tmp_path):
    repo = tmp_path / "repo"
    for f in repo_files():
        (repo / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, repo / f)
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params.update(size="smoke", replay_reps=1, replay_users="U1,U2", train_overrides="trainer.max_epochs=3")
    (repo / "params.yaml").write_text(yaml.safe_dump(params))
    venv_bin = Path(os.environ.get("VIRTUAL_ENV", ROOT / ".venv")) / "bin"
    env = dict(os.environ, PATH=f"{venv_bin}:{os.environ['PATH']}", PYTHONPATH=str(repo))
    dvc = str(venv_bin / "dvc")
    subprocess.run([dvc, "config", "--local", "core.no_scm", "true"], cwd=repo, env=env, check=True)
    first = subprocess.run([dvc, "repro"], cwd=repo, env=env, capture_output=True, text=True, timeout=1200)
    assert first.returncode == 0, first.stdout[-4000:] + first.stderr[-4000:]
    assert (repo / "reports/scleral_tables/model_comparison.md").exists()
    assert (repo / "reports/scleral_replay/table1_alpha.md").exists()
    assert (repo / "checkpoints/scleral_lstm_h500/holdout/best.ckpt").exists()
    metrics = json.loads((repo / "reports/metrics/scleral_lstm_h500.json").read_text())
    assert "beta.mean" in metrics
    assert (repo / "dvc.lock").exists()
    second = subprocess.run([dvc, "repro"], cwd=repo, env=env, capture_output=True, text=True, timeout=600)
    assert second.returncode == 0, second.stderr[-2000:]
    assert "Running stage" not in second.stdout, second.stdout
    status = subprocess.run([dvc, "status"], cwd=repo, env=env, capture_output=True, text=True, timeout=600)
    assert "up to date" in status.stdout, status.stdout
