"""Write the simulated endovascular store for a size (smoke / default / paper).

A size lists the cases, the phantom instances per kind, how many demonstrations each case gets
(spread round-robin over the case's phantom kinds and instances, the operator styles in turn), the
time limit and the action cap of a demonstration. ``size=paper`` is the paper's count (Sec. 2.5:
150 demonstrations per case I, 200 per case II, 50 per case III, by five operators); the default is
a subset (90 demonstrations) that simulates in about 2 minutes in two processes on 2 cores
(conf/dataset/endovascular.yaml).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from core.errors import UnknownNameError
from datasets.endovascular.phantom import KINDS, make_phantom
from datasets.endovascular.planner import STYLES
from datasets.endovascular.scenario import CASE_KINDS, CASES, case_group
from datasets.endovascular.schema import ENDOVASCULAR_SCHEMA
from datasets.endovascular.simulator import simulate_demonstration
from datasets.parallel import ordered_map
from datasets.progress import bar_disabled
from datasets.seeding import indexed_seed
from datasets.store.frames import FrameEncoding
from datasets.store.writer import StoreWriter


def demonstration_plan(cases: list[str], demos_per_case: dict[str, int], instances: int, styles: list[str],
                       kinds: list[str] | None = None) -> list[tuple[str, str, int, str, int]]:
    """(case, kind, instance, style, repeat) of every demonstration: per case its count, cycling
    through the (kind, instance) cells of the case (instance-major; each case of a group starts where
    the previous one stopped, so a group's cases together cover every cell) and through the styles."""
    for c in cases:
        if c not in CASES:
            raise UnknownNameError(f"dataset.sizes: unknown case '{c}'; valid: {', '.join(CASES)}")
    bad = [s for s in styles if s not in STYLES]
    if bad:
        raise UnknownNameError(f"dataset.simulate.styles: unknown {bad}; valid: {', '.join(STYLES)}")
    plan = []
    offset: dict[str, int] = {}
    for ci, case in enumerate(cases):
        group = case_group(case)
        n = int(demos_per_case.get(case, demos_per_case.get(group, 0)))
        case_kinds = [k for k in CASE_KINDS[group] if kinds is None or k in kinds]
        cells = [(k, i) for i in range(instances) for k in case_kinds]
        start = offset.get(group, 0)
        for d in range(n):
            kind, inst = cells[(start + d) % len(cells)]
            plan.append((case, kind, inst, styles[(d + ci) % len(styles)], (start + d) // len(cells)))
        offset[group] = start + n
    return plan


def recording_id(case: str, kind: str, instance: int, style: str, repeat: int) -> str:
    c = case.replace("(", "").replace(")", "")
    return f"{c}-{kind}-{instance}-{style}-r{repeat}"


def simulate_store(path: str | Path, plan: list[tuple[str, str, int, str, int]], settings: dict[str, Any], seed: int = 0,
                   time_limit_s: float = 100.0, max_actions: int = 600, frame_encoding: FrameEncoding | str | None = None,
                   progress: bool | None = None, workers: int = 1) -> Path:
    """Simulate every demonstration of ``plan`` into the store at ``path``; ``settings`` holds the
    physics, robot and render config mappings. ``workers`` > 1 simulates in that many processes
    (each demonstration is seeded by its plan entry, and the store is written in plan order, so
    the store is the same for any number of workers)."""
    jobs = [(entry, settings, seed, time_limit_s, max_actions) for entry in plan]
    with StoreWriter(path, ENDOVASCULAR_SCHEMA, frame_encoding=frame_encoding) as writer:
        _write_all(writer, ordered_map(_simulate_entry, jobs, workers), len(jobs), progress)
    return Path(path)


def _write_all(writer: StoreWriter, results: Iterable[tuple[str, dict, dict]], n: int, progress: bool | None) -> None:
    for rid, channels, meta in tqdm(results, total=n, desc="simulate endovascular demonstrations", disable=bar_disabled(progress)):
        hz = float(meta["sample_hz"])
        writer.add(rid, channels, meta, rates={"force": hz, "force_mode": hz, "force_time_s": hz})


def _simulate_entry(job: tuple) -> tuple[str, dict, dict]:
    """One plan entry -> (recording id, channels, meta)."""
    (case, kind, inst, style, rep), settings, seed, time_limit_s, max_actions = job
    ph = make_phantom(kind, inst, seed, plaque=case_group(case) == "III")
    s = indexed_seed(seed, (100_003, CASES.index(case)), (10_007, KINDS.index(kind)), (1_009, inst), (31, rep),
                     (7, list(STYLES).index(style)))
    channels, meta = simulate_demonstration(ph, case, style, s, settings.get("physics"), settings.get("robot"),
                                            settings.get("render"), time_limit_s, max_actions)
    rid = recording_id(case, kind, inst, style, rep)
    meta.update({"recording": rid, "repeat": rep, "source": "simulator"})
    return rid, channels, meta


def _plain(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def simulate_from_config(cfg: DictConfig, progress: bool | None = None) -> Path:
    """Write the simulated demonstrations of ``cfg.size`` to ``cfg.dataset.store``."""
    d = cfg.dataset
    if cfg.size not in d.sizes:
        raise UnknownNameError(f"dataset.sizes has no size '{cfg.size}'; valid: {sorted(d.sizes)}")
    size = d.sizes[cfg.size]
    kinds = list(size.kinds) if size.get("kinds") else None
    plan = demonstration_plan(list(size.cases), dict(_plain(size.demos_per_case)), int(size.instances), list(d.simulate.styles), kinds)
    render = dict(_plain(d.render))
    if size.get("frame_hw"):
        render["size"] = list(size.frame_hw)
    settings = {"physics": _plain(d.physics), "robot": _plain(d.robot), "render": render}
    enc = FrameEncoding.from_config(_plain(d.simulate.get("frame_encoding")))
    return simulate_store(d.store, plan, settings, int(d.simulate.seed), float(size.time_limit_s), int(size.max_actions), enc, progress,
                          int(d.simulate.get("workers", 1)))
