"""The paper's cases (Sec. 2.5) as start states in a phantom.

  I(a) / I(b)     medical model; the J tip starts bent towards / against the target branch
  II(a) / II(b)   designed models; likewise
  II(c)           designed models; the wire starts in a wrong branch (steered there before the clock
                  starts) and must be pulled back to the junction, rotated and pushed on
  III(a) / III(b) medical model with a plaque before the first junction; the J tip starts bent away
                  from / towards the plaque's wall, so it passes directly / is blocked and needs avoid

"Towards the target branch" is the J side the expert wants at the route's first junction with a wrong
branch (``ExpertPlanner.desired_side``). Rotation 0 bends the tip to +y (left); 180 to the right; the
start rotation gets +-``jitter_deg`` of noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import ConfigError, UnknownNameError
from datasets.endovascular.phantom import Phantom
from datasets.endovascular.physics import StartState

CASES = ("I(a)", "I(b)", "II(a)", "II(b)", "II(c)", "III(a)", "III(b)")
CASE_KINDS = {"I": ("medical",), "II": ("designed_1", "designed_2", "designed_3"), "III": ("medical",)}


def case_group(case: str) -> str:
    """'I', 'II' or 'III' of a case label."""
    if case not in CASES:
        raise UnknownNameError(f"unknown case '{case}'; valid: {', '.join(CASES)}")
    return case.split("(")[0]


@dataclass(frozen=True)
class Scenario:
    """A case in a phantom: the start state and the target (2,) mm."""

    case: str
    phantom_id: str
    start: StartState
    target: np.ndarray


def first_junction_side(ph: Phantom) -> float:
    """The J side (+1 left, -1 right) wanted at the route's first junction with a wrong branch."""
    from datasets.endovascular.planner import ExpertPlanner

    planner = ExpertPlanner("steady")
    planner._prepare(ph)
    return planner._junctions[0][1] if planner._junctions else 1.0


def _rotation_for(side: float) -> float:
    return 0.0 if side > 0 else 180.0


def make_scenario(phantom: Phantom, case: str, rng: np.random.Generator, jitter_deg: float = 15.0) -> Scenario:
    """The start of ``case`` in ``phantom`` (checked against the case's phantom kinds)."""
    group = case_group(case)
    if phantom.kind not in CASE_KINDS[group]:
        raise ConfigError(f"case {case} runs on {'/'.join(CASE_KINDS[group])} phantoms, not '{phantom.kind}' ({phantom.id})")
    if group == "III" and not phantom.plaques:
        raise ConfigError(f"case {case} needs a phantom with a plaque; {phantom.id} has none (make_phantom(..., plaque=True))")
    jitter = float(rng.uniform(-jitter_deg, jitter_deg))
    side = first_junction_side(phantom)
    wrong = None
    if case.endswith("(a)") and group != "III":
        rot = _rotation_for(side)
    elif case.endswith("(b)") and group != "III":
        rot = _rotation_for(-side)
    elif case == "II(c)":
        branches = phantom.wrong_turns()
        wrong = int(branches[int(rng.integers(len(branches)))]) if branches else None
        rot = _rotation_for(-side)
    else:                                   # III: the plaque's side decides
        pl = phantom.plaques[0]
        rot = _rotation_for(-pl.side if case == "III(a)" else pl.side)
    return Scenario(case, phantom.id, StartState(rotation_deg=rot + jitter, wrong_branch=wrong), phantom.target.copy())
