"""Write the simulated suture store for a size (smoke / default / paper).

A size lists the skins, conditions, applications per view, training views and targets, test views
and targets, the frame size and the camera rate. ``size=paper`` is the paper's 288 training
sequences (2 skins x 2 conditions x 4 applications x 3 views x 6 targets) and 120 test sequences
(2 x 2 x 10 views x 3 targets) at 60 Hz, 240 x 320; the default is a subset for 2 CPU cores (one
test target per skin, condition and view, cycling through 1 / 2 / 3 N), see conf/dataset/suture.yaml.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig
from tqdm import tqdm

from datasets.seeding import indexed_seed
from datasets.store.frames import FrameEncoding
from datasets.store.writer import StoreWriter
from datasets.suture.schema import SKINS, SUTURE_SCHEMA
from datasets.suture.simulator import simulate_sequence


def sequence_plan(skins: list[str], conditions: list[int], train_views: list[int], train_targets: list[float], applications: int,
                  test_views: list[int], test_targets: list[float], test_targets_per_cell: int) -> list[tuple[str, int, int, float, int]]:
    """(skin, condition, view, target, application) of every sequence: all training combinations,
    and per test (skin, condition, view) ``test_targets_per_cell`` targets, cycling through the list."""
    plan = []
    for si, skin in enumerate(skins):
        for ci, cond in enumerate(conditions):
            for view in train_views:
                for app in range(applications):
                    for target in train_targets:
                        plan.append((skin, int(cond), int(view), float(target), app))
            for vi, view in enumerate(test_views):
                for k in range(test_targets_per_cell):
                    plan.append((skin, int(cond), int(view), float(test_targets[(vi + si + ci + k) % len(test_targets)]), 0))
    return plan


def sequence_id(skin: str, cond: int, view: int, target: float, app: int) -> str:
    return f"{skin}-c{cond}-v{view:02d}-a{app}-f{int(round(target * 100)):03d}"


def simulate_store(path: str | Path, plan: list[tuple[str, int, int, float, int]], frame_hw: tuple[int, int], rate_hz: float,
                   seed: int = 0, frame_encoding: FrameEncoding | str | None = "jpeg", progress: bool = True) -> Path:
    with StoreWriter(path, SUTURE_SCHEMA, frame_encoding=frame_encoding) as writer:
        for skin, cond, view, target, app in tqdm(plan, desc="simulate suture sequences", disable=not progress):
            s = indexed_seed(seed, (100_003, list(SKINS).index(skin)), (10_007, cond), (1_009, view), (31, int(round(target * 100))), (7, app))
            channels, meta = simulate_sequence(skin, cond, view, target, s, frame_hw, rate_hz)
            rid = sequence_id(skin, cond, view, target, app)
            meta.update({"sequence": rid, "application": app, "source": "simulator"})
            writer.add(rid, channels, meta, rates={k: rate_hz for k in ("time", "force", "tool_pos", "frames")})
    return Path(path)


def simulate_from_config(cfg: DictConfig, progress: bool = True) -> Path:
    """Write the simulated sequences of ``cfg.size`` to ``cfg.dataset.store``."""
    d, size = cfg.dataset, cfg.dataset.sizes[cfg.size]
    plan = sequence_plan(list(d.simulate.skins), list(d.simulate.conditions), list(size.train_views), list(size.train_targets),
                         int(size.applications), list(size.test_views), list(size.test_targets), int(size.test_targets_per_cell))
    enc = FrameEncoding.from_config(d.simulate.frame_encoding)
    return simulate_store(d.store, plan, (int(size.frame_hw[0]), int(size.frame_hw[1])), float(size.rate_hz), int(d.simulate.seed), enc, progress)
