"""The robot's five actions (Zhao et al. 2019, Sec. 2.2) and their duration in robot time.

The paper's action space is A = [a0..a4]: pushing forward, pushing forward synchronously with
rotating, rotating, pulling back synchronously with rotating, pulling back; pushes and pulls move the
guidewire 0.6 mm, the rotating action turns it 6 deg. The paper names one rotating action, so every
rotation here turns the same way (+6 deg: counter-clockwise seen from the proximal end, looking
distally); a full turn takes 60 rotating actions. The combined actions run both axes at once
(synchronously), so they last as long as the slower axis.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from core.errors import ConfigError, UnknownNameError


@dataclass(frozen=True)
class Action:
    """One robot action: ``advance_mm`` along the wire (+ push, - pull), ``rotate_deg`` about it."""

    name: str
    advance_mm: float
    rotate_deg: float


STEP_MM = 0.6
ROTATE_DEG = 6.0

ACTIONS: tuple[Action, ...] = (
    Action("push", STEP_MM, 0.0),
    Action("push_rotate", STEP_MM, ROTATE_DEG),
    Action("rotate", 0.0, ROTATE_DEG),
    Action("pull_rotate", -STEP_MM, ROTATE_DEG),
    Action("pull", -STEP_MM, 0.0),
)
N_ACTIONS = len(ACTIONS)
ACTION_NAMES = tuple(a.name for a in ACTIONS)
PUSH, PUSH_ROTATE, ROTATE, PULL_ROTATE, PULL = range(N_ACTIONS)


@dataclass(frozen=True)
class RobotSpeeds:
    """The slave robot's axis speeds: ``push_mm_s`` (mm/s, push and pull), ``rotate_deg_s`` (deg/s)."""

    push_mm_s: float = 2.4
    rotate_deg_s: float = 40.0

    def __post_init__(self) -> None:
        if self.push_mm_s <= 0 or self.rotate_deg_s <= 0:
            raise ConfigError(f"robot speeds must be > 0, got push_mm_s={self.push_mm_s}, rotate_deg_s={self.rotate_deg_s}")

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | "RobotSpeeds" | None) -> "RobotSpeeds":
        """From ``dataset.robot`` (keys push_mm_s, rotate_deg_s); unknown keys are an error."""
        if cfg is None:
            return cls()
        if isinstance(cfg, RobotSpeeds):
            return cfg
        extra = set(cfg) - {"push_mm_s", "rotate_deg_s"}
        if extra:
            raise UnknownNameError(f"dataset.robot: unknown keys {sorted(extra)}; valid: push_mm_s, rotate_deg_s")
        return cls(**{k: float(v) for k, v in cfg.items()})


def action(index: int) -> Action:
    """The action of label ``index``; a clear error outside 0..N_ACTIONS-1."""
    if not 0 <= int(index) < N_ACTIONS:
        raise IndexError(f"action index {index} outside 0..{N_ACTIONS - 1} ({', '.join(ACTION_NAMES)})")
    return ACTIONS[int(index)]


def action_duration_s(act: Action | int, speeds: Mapping[str, Any] | RobotSpeeds | None = None) -> float:
    """Robot time (s) of one action: both axes move at once, so the slower axis sets the duration."""
    a = action(act) if isinstance(act, int) else act
    s = RobotSpeeds.from_config(speeds)
    return max(abs(a.advance_mm) / s.push_mm_s, abs(a.rotate_deg) / s.rotate_deg_s)
