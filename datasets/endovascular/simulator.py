"""One simulated demonstration: an expert operator (``planner``) of one style drives the guidewire
(``physics``) in a phantom from a case's start (``scenario``) until the tip reaches the target or the
time limit; before each action the preprocessed camera image (``render.observe``) is recorded with
the action; the 90 Hz operating force is recorded with its mode from the physics events."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from datasets.endovascular.phantom import Phantom
from datasets.endovascular.physics import GuidewireSim
from datasets.endovascular.planner import ExpertPlanner
from datasets.endovascular.render import RenderConfig, observe
from datasets.endovascular.scenario import make_scenario


def simulate_demonstration(phantom: Phantom, case: str, style: str, seed: int, physics: Mapping[str, Any] | None = None,
                           robot: Mapping[str, Any] | None = None, render: Mapping[str, Any] | RenderConfig | None = None,
                           time_limit_s: float = 100.0, max_actions: int = 600) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Channels (frames, action, step_time_s on the decision clock; force, force_mode, force_time_s
    at 90 Hz) and manifest fields of one demonstration."""
    rng = np.random.default_rng(seed)
    scenario = make_scenario(phantom, case, rng)
    sim = GuidewireSim(phantom, physics, int(rng.integers(2**31)), robot)
    sim.reset(scenario.start)
    wrong_start = sim.in_wrong_branch()
    planner = ExpertPlanner(style, np.random.default_rng([seed, 1]))
    render_rng = np.random.default_rng([seed, 2])
    frames, actions, times = [], [], []
    while not sim.reached_target() and sim.time_s < time_limit_s and len(actions) < max_actions:
        frames.append(observe(sim, render, render_rng))
        a = int(planner.act(sim))
        times.append(sim.time_s)
        actions.append(a)
        sim.apply(a)
    if not actions:                       # started inside the target area: one frame, no decision to learn
        raise RuntimeError(f"{phantom.id} {case}: the start lies in the target area; nothing to demonstrate")
    force = sim.force_history().astype(np.float32)
    mode = sim.event_history().astype(np.int8)
    hz = sim.p.sample_hz
    channels = {"frames": np.stack(frames), "action": np.asarray(actions, np.int64), "step_time_s": np.asarray(times, np.float64),
                "force": force, "force_mode": mode, "force_time_s": np.arange(1, len(force) + 1) / hz}
    meta = {"phantom": phantom.id, "phantom_kind": phantom.kind, "phantom_index": phantom.index, "case": case, "style": style,
            "success": bool(sim.reached_target()), "duration_s": float(sim.time_s), "wrong_start": bool(wrong_start),
            "start_rotation_deg": float(scenario.start.rotation_deg), "abnormal_fraction": float(mode.mean()) if len(mode) else 0.0,
            "seed": int(seed), "sample_hz": float(hz)}
    return channels, meta
