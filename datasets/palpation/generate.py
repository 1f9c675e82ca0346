"""Write the simulated palpation store for a size (smoke / default / paper)."""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from datasets.palpation.scene import TASKS
from datasets.palpation.schema import PALPATION_SCHEMA
from datasets.palpation.simulator import Rates, simulate_recording
from datasets.palpation.tissue import TISSUES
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
    return int(base_seed) * 1_000_003 + int(operator[1:]) * 100_003 + int(tissue[1:]) * 1_009 + TASKS.index(task) * 101 + rep


def simulate_store(path: str | Path, plan: list[tuple[str, str, str, int]], duration_s: float, frame_size: int, seed: int = 0,
                   rates: Rates | None = None, progress: bool = True) -> Path:
    rates = rates or Rates()
    with StoreWriter(path, PALPATION_SCHEMA) as writer:
        for operator, tissue, task, rep in tqdm(plan, desc="simulate palpation recordings", disable=not progress):
            s = recording_seed(seed, operator, tissue, task, rep)
            channels, meta = simulate_recording(tissue, task, operator, duration_s, s, frame_size, rates)
            meta["source"] = "simulator"
            clock_rate = {"time": rates.force_hz, "force": rates.force_hz, "imu_time": rates.imu_hz, "imu_left": rates.imu_hz,
                          "imu_right": rates.imu_hz, "frame_time": rates.video_hz, "frames": rates.video_hz}
            writer.add(f"{operator}-{tissue}-{task}-{rep:02d}", channels, meta, rates=clock_rate)
    return Path(path)
