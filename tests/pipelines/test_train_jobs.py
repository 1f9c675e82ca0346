"""dvc.yaml's train@<family>: a family's train.py jobs from the parameters file, a bounded number at a time,
every job run to its end and the failures named (as ``xargs -P`` did before)."""

from __future__ import annotations

import sys

import pytest

from core.errors import ConfigError
from pipelines import train_jobs
from pipelines.train_jobs import family_jobs, job_command, run_jobs


def test_family_jobs_read_the_family_list(tmp_path):
    p = tmp_path / "params.yaml"
    p.write_text("size: smoke\ntrain_jobs:\n  a: [x1, 'x2, x3']\n  b: []\n")
    assert family_jobs(p, "a") == ["x1", "x2,x3"]
    with pytest.raises(ConfigError, match=r"train_jobs\.b must be a non-empty list.*families listed: a, b"):
        family_jobs(p, "b")
    with pytest.raises(ConfigError, match=r"train_jobs\.c"):
        family_jobs(p, "c")


def test_a_job_is_one_hydra_multirun_with_the_overrides():
    assert job_command("a,b", ["size=smoke", "seed=1"], python="py") == ["py", "train.py", "-m", "experiment=a,b", "size=smoke", "seed=1"]


def _sleeper(tmp, name: str, code: int = 0) -> list[str]:
    """A job that records its start and end times (s) in <tmp>/<name> and exits with ``code``."""
    return [sys.executable, "-c", f"import time,sys; t=time.time(); time.sleep(0.4); "
            f"open({str(tmp / name)!r},'w').write(f'{{t}} {{time.time()}}'); sys.exit({code})"]


def _spans(tmp, names):
    return [tuple(map(float, (tmp / n).read_text().split())) for n in names]


def test_at_most_jobs_at_a_time_and_every_job_runs_past_a_failure(tmp_path):
    names = ["j0", "j1", "j2", "j3"]
    codes = run_jobs([_sleeper(tmp_path, "j0"), _sleeper(tmp_path, "j1", 3), _sleeper(tmp_path, "j2"), _sleeper(tmp_path, "j3")],
                     jobs=2)
    assert codes == [0, 3, 0, 0]
    spans = _spans(tmp_path, names)
    for t in sorted(s for s, _ in spans):   # at any start, at most two jobs running
        assert sum(s <= t < e for s, e in spans) <= 2
    assert max(s for s, _ in spans[:2]) < min(e for _, e in spans[:2])   # the first two overlapped


def test_main_names_the_failed_jobs(tmp_path, monkeypatch, capsys):
    p = tmp_path / "params.yaml"
    p.write_text("train_jobs:\n  fam: [ok, bad]\n")
    seen = []

    def command(job, overrides):
        seen.append((job, list(overrides)))
        return [sys.executable, "-c", f"raise SystemExit({int(job == 'bad')})"]

    monkeypatch.setattr(train_jobs, "job_command", command)
    assert train_jobs.main(["fam", "--params", str(p), "--jobs", "2", "--", "size=smoke", "trainer.max_epochs=1"]) == 1
    assert seen == [("ok", ["size=smoke", "trainer.max_epochs=1"]), ("bad", ["size=smoke", "trainer.max_epochs=1"])]
    assert "1 of 2 fam jobs failed: bad" in capsys.readouterr().err
    assert train_jobs.main(["nofam", "--params", str(p)]) == 2
    p.write_text("train_jobs:\n  fam: [ok, ok2]\n")
    assert train_jobs.main(["fam", "--params", str(p)]) == 0
