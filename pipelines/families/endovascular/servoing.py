"""The eye-hand collaborative servoing algorithm (Zhao et al. 2019, Sec. 2.4): at each decision the
force-mode recogniser classifies the last M operating-force values; normal -> the action of maximum
probability from the action probability estimator on the current image; abnormal -> the avoiding
actions: pull the wire back ``pull_back_mm`` (whole pull actions) and then rotate it
``rotate_deg`` (whole rotate actions), executed one per decision before the networks are asked
again.

``max_rotations`` (not in the paper; None = the paper's controller): after that many rotate
decisions in a row on a normal force mode (e.g. 30 x 6 deg: a half turn, every in-plane J side swept),
the next normal decision takes the most probable action other than the pure rotation - the
memoryless network otherwise can spin the J tip on the spot until the time limit.

The networks enter as two callables, so the same controller runs the CNNs, the threshold baseline
of the force mode, or none (``force_mode=None``: image only, the force is not consulted):
``action_probs(image (H, W) uint8) -> (n_actions,)`` and ``force_mode(window (M,) N) -> 0 / 1``.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from core.errors import ConfigError


@dataclass(frozen=True)
class AvoidSpec:
    """The avoiding manoeuvre: pull back (mm), then rotate (deg)."""

    pull_back_mm: float = 3.0
    rotate_deg: float = 30.0

    def __post_init__(self) -> None:
        if self.pull_back_mm < 0 or self.rotate_deg < 0:
            raise ConfigError(f"avoid.pull_back_mm and avoid.rotate_deg must be >= 0, got {self}")


def avoid_sequence(spec: AvoidSpec, actions: Sequence, pull: int, rotate: int) -> list[int]:
    """Action indices of one avoiding manoeuvre: ceil(pull_back / step) pulls, then ceil(angle / step) rotations."""
    n_pull = math.ceil(spec.pull_back_mm / abs(actions[pull].advance_mm) - 1e-9) if spec.pull_back_mm > 0 else 0
    n_rot = math.ceil(spec.rotate_deg / abs(actions[rotate].rotate_deg) - 1e-9) if spec.rotate_deg > 0 else 0
    return [pull] * n_pull + [rotate] * n_rot


def find_action(actions: Sequence, advance: int, rotates: bool) -> int:
    """Index of the action whose advance has the sign ``advance`` (-1, 0, +1) and that rotates or not."""
    for i, a in enumerate(actions):
        if int(np.sign(a.advance_mm)) == advance and (a.rotate_deg != 0) == rotates:
            return i
    raise ConfigError(f"no action with advance sign {advance} and rotation {rotates} in {[a.name for a in actions]}")


class EyeHandServo:
    """One controller per episode (``reset`` between episodes); ``decide(image, force_history)`` -> action index.

    ``log`` holds one entry per decision: (mode consulted: -1 queued avoid / 0 normal / 1 abnormal,
    action index); ``n_avoid`` counts the abnormal detections (obstacle avoiding attempts)."""

    def __init__(self, action_probs: Callable[[np.ndarray], np.ndarray], force_mode: Callable[[np.ndarray], int] | None,
                 actions: Sequence, avoid: AvoidSpec | None = None, window: int = 50, max_rotations: int | None = None) -> None:
        self.action_probs, self.force_mode, self.actions = action_probs, force_mode, tuple(actions)
        if max_rotations is not None and int(max_rotations) < 1:
            raise ConfigError(f"navigation.max_rotations must be >= 1 or null, got {max_rotations}")
        self.max_rotations = None if max_rotations is None else int(max_rotations)
        self.avoid = avoid or AvoidSpec()
        self.window = int(window)
        self.pull = find_action(self.actions, -1, False)
        self.rotate = find_action(self.actions, 0, True)
        self.manoeuvre = avoid_sequence(self.avoid, self.actions, self.pull, self.rotate)
        self.reset()

    def reset(self) -> None:
        self.queue: deque[int] = deque()
        self.log: list[tuple[int, int]] = []
        self.n_avoid = 0
        self.n_rotating = 0          # pure rotate decisions in a row (normal mode)

    def mode(self, force_history: np.ndarray) -> int:
        """The force mode of the last ``window`` samples (normal while fewer have been measured)."""
        f = np.asarray(force_history, dtype=np.float32).reshape(-1)
        if self.force_mode is None or len(f) < self.window:
            return 0
        return int(self.force_mode(f[-self.window:]))

    def decide(self, image: np.ndarray, force_history: np.ndarray) -> int:
        if self.queue:
            a = self.queue.popleft()
            self.log.append((-1, a))
            return a
        mode = self.mode(force_history)
        if mode == 1 and self.manoeuvre:
            self.n_avoid += 1
            self.queue.extend(self.manoeuvre)
            a = self.queue.popleft()
        else:
            p = np.asarray(self.action_probs(image), dtype=float)
            a = int(np.argmax(p))
            if a == self.rotate and self.max_rotations is not None and self.n_rotating >= self.max_rotations:
                a = int(np.argmax(np.where(np.arange(len(p)) == self.rotate, -np.inf, p)))
            self.n_rotating = self.n_rotating + 1 if a == self.rotate else 0
        self.log.append((mode, a))
        return a
