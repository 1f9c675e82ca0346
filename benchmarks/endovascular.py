"""Endovascular benchmarks (part of `make bench`), measured in the same run on one core:

1. Real-time factor of the MuJoCo guidewire phantom at the default resolution (12 + 4 cable capsules,
   1/270 s steps, events and 90 Hz force sampling included): robot time / wall time while the expert
   planner drives the wire in a designed and a medical phantom; goal >= 10x (ratio = factor / 10).
   The detail gives physics steps per second and the coarse (the default chain's, 8 + 3 capsules at
   1/180 s) and fine resolutions' factors.
2. The real-time factor with the CNN policy in the loop (render + network before every action), at the
   chain's coarse resolution, against the same phantoms driven without it; goal >= 10x.
3. The per-decision cost of the CNN policy (render + preprocess of the tip view + the action network's
   forward pass at 64 x 64, one thread) against the physics of one action (a push: 0.25 s robot time); skipped
   when models.endovascular is absent.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch

from datasets.endovascular.mjcf import PhysicsConfig
from datasets.endovascular.phantom import make_phantom
from datasets.endovascular.physics import GuidewireSim
from datasets.endovascular.planner import ExpertPlanner
from datasets.endovascular.render import RenderConfig, observe
from datasets.endovascular.scenario import make_scenario


def _resolutions() -> dict[str, dict]:
    """The physics resolutions of conf/dataset/endovascular.yaml (``physics.resolutions``)."""
    import yaml

    path = Path(__file__).resolve().parents[1] / "conf" / "dataset" / "endovascular.yaml"
    return dict(yaml.safe_load(path.read_text())["physics"]["resolutions"])


RESOLUTIONS = _resolutions()


def real_time_factor(resolution: str, n_actions: int) -> dict[str, float]:
    """Robot seconds per wall second (and steps/s, ms per action) of the expert's episodes."""
    cfg = PhysicsConfig.from_config(RESOLUTIONS[resolution])
    robot_s = wall = 0.0
    steps = actions = 0
    for kind, case in (("designed_1", "II(b)"), ("medical", "I(a)")):
        ph = make_phantom(kind, 0, 0)
        sim = GuidewireSim(ph, cfg, 0)
        sim.reset(make_scenario(ph, case, np.random.default_rng(0)).start)
        planner = ExpertPlanner("steady", np.random.default_rng(0))
        t0 = time.perf_counter()
        for _ in range(n_actions):
            if sim.reached_target():
                break
            sim.apply(planner.act(sim))
            actions += 1
        wall += time.perf_counter() - t0
        robot_s += sim.time_s
        steps += int(round(sim.time_s / cfg.timestep_s))
    return {"rtf": robot_s / wall, "steps_per_s": steps / wall, "ms_per_action": 1000 * wall / max(actions, 1)}


TIP_VIEW = RenderConfig(size=(64, 64), view="tip")


@contextmanager
def _cnn_policy() -> Iterator[Callable[[GuidewireSim, np.random.Generator], int] | None]:
    """One CNN decision (render the 64 x 64 tip view + ActionNet, random weights: the cost, not the skill)
    as a function of (sim, rng) -> action, on one torch thread while inside; None when models.endovascular is absent."""
    try:
        from models.endovascular.networks import ActionNet
    except ImportError:
        yield None
        return
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    net = ActionNet((64, 64)).eval()

    def decide(sim: GuidewireSim, rng: np.random.Generator) -> int:
        img = observe(sim, TIP_VIEW, rng)
        with torch.inference_mode():
            return int(net(torch.from_numpy(img).float().div(255.0)[None, None]).argmax())

    try:
        yield decide
    finally:
        torch.set_num_threads(before)


def policy_cost(reps: int) -> dict[str, float] | None:
    """Milliseconds of one CNN decision (render + network) and of one push's physics."""
    with _cnn_policy() as decide:
        if decide is None:
            return None
        sim = GuidewireSim(make_phantom("designed_1", 0, 0), None, 0)
        rng = np.random.default_rng(0)
        decide(sim, rng)
        t0 = time.perf_counter()
        for _ in range(reps):
            decide(sim, rng)
        decide_ms = 1000 * (time.perf_counter() - t0) / reps
        t0 = time.perf_counter()
        for _ in range(reps):
            sim.apply(0)
        push_ms = 1000 * (time.perf_counter() - t0) / reps
    return {"decide_ms": decide_ms, "push_ms": push_ms}


def real_time_factor_with_cnn(resolution: str, n_actions: int) -> dict[str, float] | None:
    """Robot seconds per wall second with the CNN policy in the loop: every decision renders the tip view and
    runs the action network, then the phantom executes the chosen action; the same phantoms as ``real_time_factor``."""
    cfg = PhysicsConfig.from_config(RESOLUTIONS[resolution])
    with _cnn_policy() as decide:
        if decide is None:
            return None
        robot_s = wall = 0.0
        for kind, case in (("designed_1", "II(b)"), ("medical", "I(a)")):
            ph = make_phantom(kind, 0, 0)
            sim = GuidewireSim(ph, cfg, 0)
            sim.reset(make_scenario(ph, case, np.random.default_rng(0)).start)
            rng = np.random.default_rng(0)
            t0 = time.perf_counter()
            for _ in range(n_actions):
                if sim.reached_target():
                    break
                sim.apply(decide(sim, rng))
            wall += time.perf_counter() - t0
            robot_s += sim.time_s
    return {"rtf": robot_s / wall}


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    n = 40 if quick else 200
    d = real_time_factor("default", n)
    f = real_time_factor("fine", n // 4)
    c = real_time_factor("coarse", n)
    out = [("guidewire phantom real-time factor / 10x (default resolution)", d["rtf"] / 10.0, ">= 1 (higher is faster)",
            f"{d['rtf']:.1f}x real time, {d['steps_per_s']:.0f} steps/s, {d['ms_per_action']:.1f} ms per action (12+4 capsules, "
            f"1/270 s, 1 core); coarse (8+3, 1/180 s, the default chain's): {c['rtf']:.1f}x; fine (24+6, 1/450 s): {f['rtf']:.1f}x")]
    loop = real_time_factor_with_cnn("coarse", n)
    if loop is not None:
        out.append(("guidewire phantom real-time factor with the CNN policy in the loop / 10x (coarse, the chain's)", loop["rtf"] / 10.0,
                    ">= 1 (higher is faster)", f"{loop['rtf']:.1f}x real time with a render + ActionNet decision before every action "
                    f"(without the policy, the expert's: {c['rtf']:.1f}x; 1 core, 1 torch thread)"))
    p = policy_cost(10 if quick else 50)
    if p is not None:
        out.append(("CNN policy decision / physics of one push", p["decide_ms"] / p["push_ms"], "the policy's share (lower is cheaper)",
                    f"{p['decide_ms']:.2f} ms per decision (render the 64 x 64 tip view + ActionNet, 1 thread) vs {p['push_ms']:.2f} ms "
                    f"physics per 0.25 s push"))
    return out
