"""Write the simulated palpation store for a size (smoke / default / paper)."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig
from tqdm import tqdm

from datasets.palpation.scene import TASKS
from datasets.palpation.schema import PALPATION_SCHEMA
from datasets.palpation.simulator import Rates, simulate_recording
from datasets.palpation.tissue import TISSUES
from datasets.progress import bar_disabled
from datasets.seeding import indexed_seed
from datasets.store.writer import StoreWriter


def recording_plan(operators: list[str], per_cell: int, bimanual_t150: int | None = None) -> list[tuple[str, str, str, int]]:
    """(operator, tissue, task, repetition) for every recording: ``per_cell`` recordings per task and
    tissue, spread evenly over the operators (the paper: 20 per task and tissue, 10 bimanual on T150)."""
    plan = []
    for tissue in TISSUES:
        for task in TASKS:
            n = bimanual_t150 if (bimanual_t150 is not None and tissue == "T150" and task == "bimanual") else per_cell
            for i in range(n):
                plan.append((operators[i % len(operators)], tissue, task, i // len(operators)))
    return plan


def recording_seed(base_seed: int, operator: str, tissue: str, task: str, rep: int) -> int:
    return indexed_seed(base_seed, (100_003, int(operator[1:])), (1_009, int(tissue[1:])), (101, TASKS.index(task)), (1, rep))


def simulate_store(path: str | Path, plan: list[tuple[str, str, str, int]], duration_s: float, frame_size: int, seed: int = 0,
                   rates: Rates | None = None, progress: bool | None = None, kinematics: bool = False) -> Path:
    rates = rates or Rates()
    with StoreWriter(path, PALPATION_SCHEMA) as writer:
        for operator, tissue, task, rep in tqdm(plan, desc="simulate palpation recordings", disable=bar_disabled(progress)):
            s = recording_seed(seed, operator, tissue, task, rep)
            channels, meta = simulate_recording(tissue, task, operator, duration_s, s, frame_size, rates, kinematics)
            meta["source"] = "simulator"
            clock_rate = {"time": rates.force_hz, "force": rates.force_hz, "imu_time": rates.imu_hz, "imu_left": rates.imu_hz,
                          "imu_right": rates.imu_hz, "frame_time": rates.video_hz, "frames": rates.video_hz,
                          "kin_time": rates.imu_hz, "kinematics": rates.imu_hz}
            writer.add(f"{operator}-{tissue}-{task}-{rep:02d}", channels, meta, rates=clock_rate)
    return Path(path)


def simulate_from_config(cfg: DictConfig, progress: bool | None = None) -> Path:
    """Write the simulated recordings of ``cfg.size`` to ``cfg.dataset.store``."""
    size = cfg.dataset.sizes[cfg.size]
    plan = recording_plan(list(cfg.dataset.simulate.operators), int(size.per_cell), size.get("bimanual_t150"))
    return simulate_store(cfg.dataset.store, plan, float(size.duration_s), int(size.frame_size), seed=int(cfg.dataset.simulate.seed),
                          progress=progress, kinematics=bool(cfg.dataset.simulate.get("kinematics", False)))
