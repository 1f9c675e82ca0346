"""One experiment over several training processes (DDP started by torchrun, srun or Lightning's own
launcher): global rank 0 tracks and writes, the other ranks follow it through the same folds.

Every rank runs ``train.py`` from the start, and every rank must enter each fold's ``trainer.fit``
(the collectives need them all). Rank 0 decides what runs: the parent run, whether it resumes and
which folds are already complete; it writes that plan (``<checkpoint_dir>/launch_plan.json``, keyed
by the launch's id so a plan of an earlier launch is never read) and the followers wait for it,
then fit the same folds with no tracking and their reports in a scratch folder of their own."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from lightning.fabric.utilities.rank_zero import rank_zero_only

from datasets.store.writer import atomic_write_text

PLAN_FILE = "launch_plan.json"


def global_rank() -> int:
    """This process's global rank (0 when not launched distributed): Lightning reads RANK, LOCAL_RANK,
    SLURM_PROCID or JSM_NAMESPACE_RANK at import."""
    return int(getattr(rank_zero_only, "rank", 0) or 0)


def launch_id() -> str:
    """What one launch's processes share and a later launch does not: torchrun's run id, Slurm's
    job and step, else the rendezvous address (Lightning's own launcher picks a free port)."""
    env = os.environ
    if env.get("TORCHELASTIC_RUN_ID"):
        return "torchrun:" + env["TORCHELASTIC_RUN_ID"] + ":" + env.get("MASTER_PORT", "")
    if env.get("SLURM_JOB_ID"):
        return f"slurm:{env['SLURM_JOB_ID']}.{env.get('SLURM_STEP_ID', '')}"
    return f"rendezvous:{env.get('MASTER_ADDR', '')}:{env.get('MASTER_PORT', '')}"


def write_plan(checkpoint_dir: Path, plan: dict[str, Any]) -> None:
    """Rank 0: the decisions the followers need (``parent``, ``resumed``, ``done`` fold names)."""
    atomic_write_text(Path(checkpoint_dir) / PLAN_FILE, json.dumps({**plan, "launch": launch_id()}))


def wait_for_plan(checkpoint_dir: Path, timeout_s: float = 1800.0, poll_s: float = 0.5) -> dict[str, Any]:
    """A follower: rank 0's plan of this launch (read once it is there); a clear error after ``timeout_s``."""
    path = Path(checkpoint_dir) / PLAN_FILE
    deadline = time.monotonic() + timeout_s
    me = launch_id()
    while True:
        try:
            plan = json.loads(path.read_text())
            if plan.get("launch") == me:
                return plan
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        if time.monotonic() > deadline:
            raise TimeoutError(f"rank {global_rank()}: no plan of launch {me} from rank 0 in {path} after {timeout_s:.0f} s "
                               "(did rank 0 fail? paths.root must be storage every node shares)")
        time.sleep(poll_s)
