"""Runs one family's ``train.py`` jobs of a parameters file (``train_jobs.<family>`` of ``params.yaml``, the
experiment list of ``dvc.yaml``'s train stage), ``--jobs`` at a time, each a Hydra multirun
(``train.py -m experiment=<job> <overrides>``; a job ``a,b`` runs both experiments in one process).
Every job runs to its end; the exit status is 1 when any failed (they are named), as ``xargs -P`` does.

    python -m pipelines.train_jobs <family> --jobs 2 -- size=default trainer.enable_progress_bar=false
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import yaml

from core.errors import ConfigError


def family_jobs(params_file: str | Path, family: str, key: str = "train_jobs") -> list[str]:
    """The ``key.<family>`` list of ``params_file``: ``train.py`` jobs, each an experiment name or a comma list."""
    params = yaml.safe_load(Path(params_file).read_text()) or {}
    jobs = (params.get(key) or {}).get(family)
    if not isinstance(jobs, list) or not jobs or not all(isinstance(j, str) and j.strip() for j in jobs):
        known = ", ".join(sorted(params.get(key) or {})) or "none"
        raise ConfigError(f"{params_file}: {key}.{family} must be a non-empty list of experiment names "
                          f"(families listed: {known})")
    return [j.replace(" ", "") for j in jobs]


def job_command(job: str, overrides: Sequence[str], python: str = sys.executable) -> list[str]:
    """``python train.py -m experiment=<job> <overrides>``."""
    return [python, "train.py", "-m", f"experiment={job}", *overrides]


def run_jobs(commands: Sequence[Sequence[str]], jobs: int = 2) -> list[int]:
    """Run ``commands`` in order, at most ``jobs`` at a time (a finished one frees its slot); their exit codes."""
    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return list(pool.map(lambda cmd: subprocess.run(list(cmd)).returncode, commands))


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("family")
    parser.add_argument("--jobs", type=int, default=2, help="jobs at a time")
    parser.add_argument("--params", default="params.yaml")
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--") if "--" in argv else len(argv)   # after --: the Hydra overrides of every job
    args = parser.parse_args(argv[:cut])
    args.overrides = argv[cut + 1:]
    try:
        jobs = family_jobs(args.params, args.family)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    codes = run_jobs([job_command(j, args.overrides) for j in jobs], args.jobs)
    failed = [j for j, c in zip(jobs, codes, strict=True) if c != 0]
    if failed:
        print(f"error: {len(failed)} of {len(jobs)} {args.family} jobs failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
