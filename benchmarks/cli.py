"""Command-line start-up (part of `make bench`), each a ratio against the eager import of the
pipeline measured in the same run (``import pipelines.fold_loop``: torch, Lightning, mlflow and the
family code, what every call paid before the imports moved into the job):

1. ``train.py --cfg job`` (prints the composed config), goal: under 3 s;
2. a refused override (``train.py no_such_key=1``, Hydra's message), goal: under 3 s;
3. an unknown ``size`` (the valid ones listed), goal: under 3 s;
4. a whole smoke run of an untrained baseline (``experiment=scleral_threshold_h500 size=smoke``:
   simulation, windows, tracking, tables), for scale: its share of the run is the import.

Each command runs in a fresh interpreter (subprocess), best of a few runs; ratio = eager import /
command, so > 1 means the command answers before the pipeline could even be imported.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _seconds(args: list[str], cwd: Path, repeats: int, ok: bool) -> float:
    """Best wall time (s) of ``python <args>`` over ``repeats`` runs; ``ok``: it must exit 0 (else non-zero)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HYDRA_FULL_ERROR": "0"}
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True)
        best = min(best, time.perf_counter() - t0)
        if (proc.returncode == 0) != ok:
            raise RuntimeError(f"benchmark command {args} exited {proc.returncode}: {proc.stderr[-2000:]}")
    return best


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    repeats = 1 if quick else 3
    train = str(ROOT / "train.py")
    root = [f"paths.root={tmp}", f"tracking.uri=sqlite:///{tmp}/mlflow.db", "hydra.run.dir=" + str(tmp / "outputs")]
    eager = _seconds(["-c", "import pipelines.fold_loop"], tmp, repeats, ok=True)
    out = []
    for name, args, ok in (
        ("train.py --cfg job", [train, "--cfg", "job"], True),
        ("train.py, a refused override", [train, "no_such_key=1"], False),
        ("train.py, an unknown size", [train, "size=huge", *root], False),
    ):
        t = _seconds(args, tmp, repeats, ok)
        out.append((f"CLI start-up: {name} / eager pipeline import", eager / t, ">= 1, answer < 3 s",
                    f"{t:.2f} s vs {eager:.2f} s import ({'met' if t < 3 else 'NOT met'})"))
    if not quick:
        t = _seconds([train, "experiment=scleral_threshold_h500", "size=smoke", *root], tmp, 1, ok=True)
        out.append(("CLI: a smoke run of the untrained threshold / eager pipeline import", eager / t, "(for scale)",
                    f"{t:.1f} s in all, {eager:.1f} s of it the import"))
    return out
