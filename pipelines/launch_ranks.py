"""One experiment over several training processes (DDP started by torchrun, srun or Lightning's own
launcher): global rank 0 tracks and writes, the other ranks follow it through the same folds.

Every rank runs ``train.py`` from the start, and every rank must enter each fold's ``trainer.fit``
(the collectives need them all). Rank 0 decides what runs: the parent run, whether it resumes and
which folds are already complete, and shares that plan with the followers, which then fit the
same folds with no tracking and their reports in a scratch folder of their own:

- torchrun's workers: a key in the elastic agent's own store (``MASTER_ADDR:MASTER_PORT``, one store
  per launch; the key names the restart), which every worker reaches as a client, so nothing is
  left for Lightning's process group to trip over;
- otherwise (srun tasks, the children Lightning's ``ddp`` launcher starts at the first fit): a file
  ``<checkpoint_dir>/launch_plan.json`` keyed by the launch, which a later launch never reads: the
  id rank 0 puts in its environment for the children it starts, or Slurm's job, step and restart.
"""

from __future__ import annotations

import json
import os
import time
import uuid
from datetime import timedelta
from pathlib import Path
from typing import Any

import torch.distributed as dist

from core.files import atomic_write_text

PLAN_FILE = "launch_plan.json"
LAUNCH_ENV = "SURGFORCE_LAUNCH_ID"
TORCHRUN_ENV = ("TORCHELASTIC_USE_AGENT_STORE", "TORCHELASTIC_RUN_ID", "TORCHELASTIC_RESTART_COUNT", "MASTER_ADDR", "MASTER_PORT")


def global_rank() -> int:
    """0 for the process of a launch that tracks and writes, > 0 for the others, from the launcher's
    environment as Lightning reads it (RANK; else LOCAL_RANK on NODE_RANK, set for the children of
    Lightning's own launcher, checked before SLURM_PROCID, which Slurm sets even for one task; else
    SLURM_PROCID, JSM_NAMESPACE_RANK); 0 when not launched distributed. Read from the environment each
    time, never from Lightning's ``rank_zero_only.rank``, which any Trainer built in the process sets."""
    env = os.environ
    if env.get("RANK"):
        return int(env["RANK"])
    if env.get("LOCAL_RANK"):
        return int(env["LOCAL_RANK"]) + int(env.get("NODE_RANK") or 0)
    for key in ("SLURM_PROCID", "JSM_NAMESPACE_RANK"):
        if env.get(key):
            return int(env[key])
    return 0


def launch_id() -> str | None:
    """What one launch's processes share and a later launch does not: the id rank 0 gave the children
    it started, else Slurm's job, step and restart count for a multi-task step, else None."""
    env = os.environ
    if env.get(LAUNCH_ENV):
        return env[LAUNCH_ENV]
    if env.get("SLURM_JOB_ID") and int(env.get("SLURM_NTASKS", "1")) > 1:
        return f"slurm:{env['SLURM_JOB_ID']}.{env.get('SLURM_STEP_ID', '')}.{env.get('SLURM_RESTART_COUNT', '0')}"
    return None


def share_plan(checkpoint_dir: Path, plan: dict[str, Any] | None, timeout_s: float = 1800.0) -> dict[str, Any]:
    """Rank 0 passes its ``plan`` (``parent``, ``resumed``, ``done`` fold names), a follower None; both get rank 0's plan."""
    env = os.environ
    if env.get("TORCHELASTIC_USE_AGENT_STORE") == "True" and env.get("MASTER_ADDR") and env.get("MASTER_PORT"):
        store = dist.TCPStore(env["MASTER_ADDR"], int(env["MASTER_PORT"]), is_master=False, timeout=timedelta(seconds=timeout_s))
        key = f"surgforce/launch_plan/{env.get('TORCHELASTIC_RUN_ID', '')}/{env.get('TORCHELASTIC_RESTART_COUNT', '0')}"
        if plan is not None:
            store.set(key, json.dumps(plan))
            return plan
        try:
            return json.loads(store.get(key))   # waits for rank 0's key (up to timeout_s)
        except RuntimeError as exc:
            raise TimeoutError(f"rank {global_rank()}: no plan from rank 0 in torchrun's store after {timeout_s:.0f} s "
                               f"(did rank 0 fail?): {exc}") from None
    return write_plan(checkpoint_dir, plan) if plan is not None else wait_for_plan(checkpoint_dir, timeout_s)


def write_plan(checkpoint_dir: Path, plan: dict[str, Any]) -> dict[str, Any]:
    """Rank 0's plan as a file, under this launch's id (a new one, inherited by the children Lightning's launcher starts)."""
    key = launch_id()
    if key is None:
        key = os.environ[LAUNCH_ENV] = uuid.uuid4().hex
    atomic_write_text(Path(checkpoint_dir) / PLAN_FILE, json.dumps({**plan, "launch": key}))
    return plan


def wait_for_plan(checkpoint_dir: Path, timeout_s: float = 1800.0, poll_s: float = 0.5) -> dict[str, Any]:
    """A follower: rank 0's plan of this launch, read once it is there; a clear error after ``timeout_s``."""
    path = Path(checkpoint_dir) / PLAN_FILE
    key = launch_id()
    if key is None:
        raise RuntimeError(f"rank {global_rank()}: no launch id ({LAUNCH_ENV} or a multi-task Slurm step) to find rank 0's plan in {path}")
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            plan = json.loads(path.read_text())
            if plan.get("launch") == key:
                return plan
        except (FileNotFoundError, json.JSONDecodeError):
            pass
        if time.monotonic() > deadline:
            raise TimeoutError(f"rank {global_rank()}: no plan of launch {key} from rank 0 in {path} after {timeout_s:.0f} s "
                               "(did rank 0 fail? paths.root must be storage every node shares)")
        time.sleep(poll_s)
