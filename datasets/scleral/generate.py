"""Write the simulated scleral store for a size (smoke / default / paper)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

from omegaconf import DictConfig
from tqdm import tqdm

from datasets.parallel import ordered_map
from datasets.progress import bar_disabled
from datasets.scleral.labels import peak_force_mN
from datasets.scleral.schema import SCLERAL_SCHEMA
from datasets.scleral.simulator import BEHAVIOURS, USERS, Behaviour, EyePhysics, behaviour_from_config, run_trial
from datasets.seeding import indexed_seed
from datasets.store.writer import StoreWriter


def trial_seed(base_seed: int, user: str, trial: int, condition: str = "C0") -> int:
    """Deterministic seed of one trial, independent of how many other trials are drawn."""
    cond = {"C0": 0, "C1": 1, "C2": 2, "C3": 3}.get(condition, 9)
    return indexed_seed(base_seed, (10_007, int(user[1:])), (31, trial), (1, cond))


def simulate_store(
    path: str | Path,
    train_user: str,
    train_trials: int,
    test_users: list[str],
    test_trials: int,
    seed: int = 0,
    physics: EyePhysics | None = None,
    progress: bool | None = None,
    behaviour: Behaviour | None = None,
    workers: int = 1,
) -> Path:
    """Simulate open-loop (condition C0) trials of the training user and the validation users
    (``behaviour``: how misoperations arise, default the ``paper`` preset). ``workers`` > 1 simulates
    in that many processes; each trial has its own seed and the store is written in plan order, so
    the store is the same for any number of workers."""
    behaviour = behaviour or BEHAVIOURS["paper"]
    plan = [(train_user, i) for i in range(train_trials)] + [(u, i) for u in test_users for i in range(test_trials)]
    jobs = [(user, i, seed, physics, behaviour) for user, i in plan]
    with StoreWriter(path, SCLERAL_SCHEMA) as writer:
        trials = ordered_map(_simulate_trial, jobs, workers)
        for rid, arrays, meta in tqdm(trials, total=len(jobs), desc="simulate scleral trials", disable=bar_disabled(progress)):
            rate = meta["sample_rate_hz"]
            writer.add(rid, arrays, meta, rates={k: rate for k in arrays})
    return Path(path)


def _simulate_trial(job: tuple[str, int, int, EyePhysics | None, Behaviour]) -> tuple[str, dict, dict]:
    """One trial of the plan -> (recording id, channels, meta)."""
    user, i, seed, physics, behaviour = job
    profile = USERS[user]
    arrays = run_trial(profile, trial_seed(seed, user, i), physics=physics, behaviour=behaviour)
    meta = {
        "user": user,
        "trial": i,
        "skill": profile.skill,
        "condition": "C0",
        "sample_rate_hz": (physics or EyePhysics()).sample_rate_hz,
        "source": "simulator",
        "seed": trial_seed(seed, user, i),
        "duration_s": float(arrays["time"][-1]),
        "peak_force_mN": peak_force_mN(arrays["force"]),
        "behaviour": json.dumps(asdict(behaviour), sort_keys=True),
    }
    return f"{user}-T{i:03d}", arrays, meta


def simulate_from_config(cfg: DictConfig, progress: bool | None = None) -> Path:
    """Write the simulated store of ``cfg.size`` to ``cfg.dataset.store``."""
    size = cfg.dataset.sizes[cfg.size]
    return simulate_store(
        cfg.dataset.store, train_user=cfg.dataset.simulate.train_user, train_trials=int(size.train_trials),
        test_users=list(cfg.dataset.simulate.test_users), test_trials=int(size.test_trials),
        seed=int(cfg.dataset.simulate.seed), progress=progress,
        behaviour=behaviour_from_config(cfg.dataset.simulate.get("behaviour")),
        workers=int(cfg.dataset.simulate.get("workers", 1)),
    )
