"""The one place where the closed-loop study meets the endovascular simulator (datasets/endovascular:
phantoms, scenarios, the MuJoCo guidewire, the renderer, the expert planner), so the study, the
policies and the tests see a small, stable surface: the test phantoms of a case, a scenario's start,
a simulator (its clock ``time_s`` is the robot time), the network's input image, the expert's fixed
sequence."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError


def _plain(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def actions() -> tuple:
    """The robot's actions in label order."""
    from datasets.endovascular.actions import ACTIONS

    return tuple(ACTIONS)


@dataclass(frozen=True)
class SimSettings:
    """What an episode's simulator and renderer are built from: ``dataset.physics`` (a PhysicsConfig),
    ``dataset.robot`` (RobotSpeeds: the actions' durations) and ``dataset.render`` (passed to ``observe``)."""

    physics: Any
    robot: Any
    render: Any

    @property
    def sample_hz(self) -> float:
        return float(getattr(self.physics, "sample_hz", 90.0))

    @classmethod
    def from_config(cls, cfg: DictConfig) -> "SimSettings":
        """From ``cfg.dataset`` at ``cfg.size``: the render size of the size (``sizes.<size>.frame_hw``)
        replaces ``dataset.render.size`` as the demonstration simulator does, so the networks see the
        images they were trained on."""
        from datasets.endovascular.actions import RobotSpeeds
        from datasets.endovascular.mjcf import PhysicsConfig

        d = cfg.dataset
        render = dict(_plain(d.get("render")) or {})
        hw = OmegaConf.select(d, f"sizes.{cfg.size}.frame_hw", default=None)
        if hw is not None:
            render["size"] = [int(v) for v in hw]
        return cls(PhysicsConfig.from_config(_plain(d.get("physics")) or None), RobotSpeeds.from_config(_plain(d.get("robot")) or None), render)


def make_sim(phantom: Any, settings: SimSettings, seed: int) -> Any:
    from datasets.endovascular.physics import GuidewireSim

    return GuidewireSim(phantom, settings.physics, int(seed), settings.robot)


def push_action() -> int:
    """Index of the pure push action."""
    return next(i for i, a in enumerate(actions()) if a.advance_mm > 0 and a.rotate_deg == 0)


def make_scenario(phantom: Any, case: str, rng: np.random.Generator) -> Any:
    from datasets.endovascular import scenario

    return scenario.make_scenario(phantom, case, rng)


def start_of(scenario: Any) -> Any:
    return scenario.start


def observe(sim: Any, settings: SimSettings, rng: np.random.Generator) -> np.ndarray:
    """The action network's input image (H, W) uint8 of the simulator's current state."""
    from datasets.endovascular.render import observe as render_observe

    return render_observe(sim, settings.render, rng)


def make_planner(style: str | None, rng: np.random.Generator) -> Any:
    """The expert planner of ``style`` (None: the first operator style)."""
    from datasets.endovascular.planner import STYLES, ExpertPlanner

    return ExpertPlanner(style or next(iter(STYLES)), rng)


def case_kinds(case: str) -> tuple[str, ...]:
    from datasets.endovascular.scenario import CASE_KINDS, case_group

    return tuple(CASE_KINDS[case_group(case)])


def held_out_phantoms(cfg: DictConfig, cases: list[str], index: int) -> dict[str, list[Any]]:
    """case -> the phantoms of instance ``index`` of the case's kinds (only the kinds of the size,
    ``sizes.<size>.kinds``, when it names them), with a plaque for case III, drawn as the
    demonstration simulator draws them (``dataset.simulate.seed``)."""
    from datasets.endovascular.phantom import make_phantom

    d = cfg.dataset
    seed = int(OmegaConf.select(d, "simulate.seed", default=0))
    kinds = OmegaConf.select(d, f"sizes.{cfg.size}.kinds", default=None)
    instances = OmegaConf.select(d, f"sizes.{cfg.size}.instances", default=None)
    if instances is not None and not 0 <= int(index) < int(instances):
        raise ConfigError(f"navigation.test_index {index} is not a phantom instance of size {cfg.size} (0..{int(instances) - 1})")
    out = {}
    for case in cases:
        ks = [k for k in case_kinds(case) if kinds is None or k in list(kinds)]
        if not ks:
            raise ConfigError(f"size {cfg.size} simulates no phantom kind of case {case} (kinds {list(kinds)})")
        out[case] = [make_phantom(kind, int(index), seed, plaque=case.startswith("III")) for kind in ks]
    return out


def expert_sequence(phantom: Any, source_case: str, settings: SimSettings, style: str | None, seed: int, time_limit_s: float,
                    max_actions: int) -> list[int]:
    """Yang et al.'s fixed sequence for ``phantom``: the expert planner's actions from the reference
    start of ``source_case`` (its scenario drawn from ``seed``), until the target or the limits."""
    rng = np.random.default_rng(int(seed))
    scen = make_scenario(phantom, source_case, rng)
    sim = make_sim(phantom, settings, int(seed))
    sim.reset(start_of(scen))
    planner = make_planner(style, np.random.default_rng(int(seed) + 1))
    planner.reset()
    seq: list[int] = []
    while not sim.reached_target() and sim.time_s < time_limit_s and len(seq) < max_actions:
        a = int(planner.act(sim))
        sim.apply(a)
        seq.append(a)
    return seq
