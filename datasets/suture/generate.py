"""Write the simulated suture store for a size (smoke / default / paper).

A size lists the skins, conditions, applications per view, training views and targets, test views
and targets, the frame size and the camera rate. ``size=paper`` is the paper's 288 training
sequences (2 skins x 2 conditions x 4 applications x 3 views x 6 targets) and 120 test sequences
(2 x 2 x 10 views x 3 targets) at 60 Hz, 240 x 320; the default is a subset for 2 CPU cores (one
test target per skin, condition and view, cycling through 1 / 2 / 3 N), see conf/dataset/suture.yaml.
``dataset.simulate.test_seed`` draws the test sequences from another seed (a blind test set,
``experiment=suture_table1_blind``), the training sequences unchanged.
"""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig
from tqdm import tqdm

from core.errors import ConfigError
from datasets.progress import bar_disabled
from datasets.seeding import indexed_seed
from datasets.store.frames import FrameEncoding
from datasets.store.writer import StoreWriter
from datasets.suture.schema import SKINS, SUTURE_SCHEMA
from datasets.suture.simulator import simulate_sequence


def sequence_plan(skins: list[str], conditions: list[int], train_views: list[int], train_targets: list[float], applications: int,
                  test_views: list[int], test_targets: list[float], test_targets_per_cell: int) -> list[tuple[str, int, int, float, int]]:
    """(skin, condition, view, target, application) of every sequence: all training combinations,
    and per test (skin, condition, view) ``test_targets_per_cell`` targets, cycling through the list."""
    if not 0 <= test_targets_per_cell <= len(test_targets):
        raise ConfigError(f"dataset.sizes.*.test_targets_per_cell = {test_targets_per_cell} must be 0..{len(test_targets)} "
                         f"(the number of test_targets {list(test_targets)}): more would repeat a sequence id")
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
                   seed: int = 0, frame_encoding: FrameEncoding | str | None = "jpeg", progress: bool | None = None,
                   test_seed: int | None = None, test_views: tuple[int, ...] = ()) -> Path:
    """Simulate every sequence of ``plan``, each from its own seed (``seed`` and its skin, condition,
    view, target, application). ``test_seed``: the sequences of ``test_views`` are drawn from it
    instead (a fresh, blind test set; the training sequences stay exactly the same)."""
    blind = {int(v) for v in test_views} if test_seed is not None else set()
    if test_seed is not None and not blind:
        raise ConfigError("test_seed needs the test views it applies to (test_views)")
    with StoreWriter(path, SUTURE_SCHEMA, frame_encoding=frame_encoding) as writer:
        for skin, cond, view, target, app in tqdm(plan, desc="simulate suture sequences", disable=bar_disabled(progress)):
            base = int(test_seed) if int(view) in blind else seed
            s = indexed_seed(base, (100_003, list(SKINS).index(skin)), (10_007, cond), (1_009, view), (31, int(round(target * 100))), (7, app))
            channels, meta = simulate_sequence(skin, cond, view, target, s, frame_hw, rate_hz)
            rid = sequence_id(skin, cond, view, target, app)
            meta.update({"sequence": rid, "application": app, "source": "simulator"})
            writer.add(rid, channels, meta, rates={k: rate_hz for k in ("time", "force", "tool_pos", "frames")})
    return Path(path)


def simulate_from_config(cfg: DictConfig, progress: bool | None = None) -> Path:
    """Write the simulated sequences of ``cfg.size`` to ``cfg.dataset.store``."""
    d, size = cfg.dataset, cfg.dataset.sizes[cfg.size]
    plan = sequence_plan(list(d.simulate.skins), list(d.simulate.conditions), list(size.train_views), list(size.train_targets),
                         int(size.applications), list(size.test_views), list(size.test_targets), int(size.test_targets_per_cell))
    enc = FrameEncoding.from_config(d.simulate.frame_encoding)
    test_seed = d.simulate.get("test_seed")
    if test_seed is not None and set(size.test_views) & set(size.train_views):
        raise ConfigError(f"dataset.simulate.test_seed: test views {sorted(set(size.test_views) & set(size.train_views))} are also training views")
    return simulate_store(d.store, plan, (int(size.frame_hw[0]), int(size.frame_hw[1])), float(size.rate_hz), int(d.simulate.seed), enc, progress,
                          None if test_seed is None else int(test_seed), tuple(int(v) for v in size.test_views))
