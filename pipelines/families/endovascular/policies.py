"""The navigation policies a closed-loop episode runs, all behind one interface:
``reset(episode)`` before an episode, ``act(episode) -> action index | None`` at each decision
(None ends the episode: a replayed sequence that has run out).

- ``ServoPolicy``: the eye-hand collaborative servoing with trained networks (the action CNN and the
  force-mode CNN, or the force threshold baseline, or no force mode), chosen per case group when
  the condition trains on "case data" (case I data for case I tests, ...);
- ``FixedSequencePolicy``: Yang et al.'s method as the paper characterises it: one action sequence
  generated from a fixed start (here: the expert planner's on the test phantom from the reference
  start of the case it was "trained" on), replayed open loop whatever the actual start;
- ``RandomPolicy``: a uniformly random action each decision;
- ``ExpertPolicy``: the demonstrator (expert planner) in the loop: the upper bound.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from core.errors import ConfigError, UnknownNameError
from datasets.endovascular.datamodule import case_group, resize_frames
from pipelines.families.endovascular.servoing import AvoidSpec, EyeHandServo


@dataclass
class EpisodeState:
    """What a policy sees of a running episode: the simulator, its phantom and case, a random
    stream of its own (``rng``) and ``observe()`` (the preprocessed image of the current state)."""

    sim: Any
    phantom: Any
    case: str
    rng: np.random.Generator
    observe: Callable[[], np.ndarray]
    info: dict = field(default_factory=dict)


@dataclass
class Networks:
    """One training set's trained networks: the action module and a force-mode callable (or None)."""

    action: Any
    force_mode: Callable[[np.ndarray], int] | None
    input_hw: tuple[int, int]
    window: int = 50
    constant_action: int | None = None   # the action network replaced by this action (the trivial baseline)

    def action_probs(self, n_actions: int) -> Callable[[np.ndarray], np.ndarray]:
        if self.constant_action is None:
            return action_probs_fn(self.action, self.input_hw)
        probs = np.eye(int(n_actions))[int(self.constant_action)]
        return lambda image: probs


def action_probs_fn(module: Any, input_hw: tuple[int, int]) -> Callable[[np.ndarray], np.ndarray]:
    """(H, W) uint8 image -> (n_actions,) probabilities of an ``ActionModule`` (resized as in training)."""
    module.eval()

    def probs(image: np.ndarray) -> np.ndarray:
        img = resize_frames(np.asarray(image, dtype=np.uint8)[None], input_hw)[0].astype(np.float32) / 255.0
        with torch.inference_mode():
            return module.probabilities(torch.from_numpy(img)[None, None])[0].numpy()

    return probs


def force_mode_fn(module: Any) -> Callable[[np.ndarray], int]:
    """(M,) force window N -> 0 / 1 of a ``ForceModeModule`` (at its cut tuned on validation)."""
    module.eval()

    def mode(window: np.ndarray) -> int:
        with torch.inference_mode():
            return int(module.modes(torch.as_tensor(np.asarray(window, np.float32))[None])[0])

    return mode


class ServoPolicy:
    """Eye-hand servoing on ``networks[key]``; ``key`` is the case group with ``by_case_group``, else the one entry."""

    def __init__(self, networks: dict[str, Networks], actions, avoid: AvoidSpec, by_case_group: bool, max_rotations: int | None = None) -> None:
        if not networks:
            raise ConfigError("a servo policy needs trained networks")
        self.by_case_group = bool(by_case_group)
        self.servos = {k: EyeHandServo(n.action_probs(len(actions)), n.force_mode, actions, avoid, n.window, max_rotations)
                       for k, n in networks.items()}
        self.servo: EyeHandServo | None = None

    def select(self, case: str) -> EyeHandServo:
        key = case_group(case) if self.by_case_group else next(iter(self.servos))
        if key not in self.servos:
            raise UnknownNameError(f"no networks trained on case {key} data; trained: {sorted(self.servos)}")
        return self.servos[key]

    def applies(self, case: str) -> bool:
        return not self.by_case_group or case_group(case) in self.servos

    def reset(self, ep: EpisodeState) -> None:
        self.servo = self.select(ep.case)
        self.servo.reset()

    def act(self, ep: EpisodeState) -> int:
        return self.servo.decide(ep.observe(), ep.sim.force_history())

    @property
    def n_avoid(self) -> int:
        return self.servo.n_avoid if self.servo else 0

    def decisions(self) -> list[tuple[int, int]]:
        return list(self.servo.log) if self.servo else []


class FixedSequencePolicy:
    """Replays ``sequence_for(phantom)`` (computed once per phantom and cached) from any start;
    applies only to the cases of ``case_group(source_case)``."""

    def __init__(self, source_case: str, sequence_for: Callable[[Any], list[int]]) -> None:
        self.source_case, self.sequence_for = source_case, sequence_for
        self._cache: dict[str, list[int]] = {}
        self._seq: list[int] = []
        self._i = 0

    def applies(self, case: str) -> bool:
        """The source case's group, starts outside a wrong branch only: the paper tests Yang's method on
        cases I(a, b) and II(a, b), not on II(c) nor on case III (it takes no force into account)."""
        return case_group(case) == case_group(self.source_case) and case_group(case) != "III" and not case.endswith("(c)")

    def reset(self, ep: EpisodeState) -> None:
        pid = str(ep.phantom.id)
        if pid not in self._cache:
            self._cache[pid] = [int(a) for a in self.sequence_for(ep.phantom)]
        self._seq, self._i = self._cache[pid], 0

    def act(self, ep: EpisodeState) -> int | None:
        if self._i >= len(self._seq):
            return None
        self._i += 1
        return self._seq[self._i - 1]


class RandomPolicy:
    """A uniformly random action (the episode's own stream)."""

    def __init__(self, n_actions: int) -> None:
        self.n_actions = int(n_actions)

    def applies(self, case: str) -> bool:
        return True

    def reset(self, ep: EpisodeState) -> None:
        pass

    def act(self, ep: EpisodeState) -> int:
        return int(ep.rng.integers(self.n_actions))


class ExpertPolicy:
    """The expert planner of one operator style in the loop."""

    def __init__(self, make_planner: Callable[[np.random.Generator], Any]) -> None:
        self.make_planner = make_planner
        self.planner = None

    def applies(self, case: str) -> bool:
        return True

    def reset(self, ep: EpisodeState) -> None:
        self.planner = self.make_planner(ep.rng)
        self.planner.reset()

    def act(self, ep: EpisodeState) -> int:
        return int(self.planner.act(ep.sim))


class DaggerPolicy:
    """DAgger's mixture policy of one round (Ross, Gordon and Bagnell 2011): at every decision the
    learner (a ``ServoPolicy``: the action network through the eye-hand servoing) proposes its action
    and the memoryless expert (``ExpertPlanner.label``: privileged simulator state, never seen by the
    learner) labels the state; the expert's action is executed with probability ``beta``, the
    learner's otherwise. Every visited state is kept: the learner's input image (H, W) uint8, as the
    action network is trained on it, and the expert's label. ``episode_data()`` gives them."""

    def __init__(self, learner: ServoPolicy, make_labeller: Callable[[np.random.Generator], Any], beta: float) -> None:
        if not 0.0 <= float(beta) <= 1.0:
            raise ConfigError(f"dagger beta must be in [0, 1], got {beta}")
        self.learner, self.make_labeller, self.beta = learner, make_labeller, float(beta)

    def applies(self, case: str) -> bool:
        return self.learner.applies(case)

    def reset(self, ep: EpisodeState) -> None:
        self.learner.reset(ep)
        self.labeller = self.make_labeller(np.random.default_rng(ep.rng.integers(2**31)))
        self.mix_rng = np.random.default_rng(ep.rng.integers(2**31))
        self.images: list[np.ndarray] = []
        self.labels: list[int] = []
        self.executed_expert: list[bool] = []
        self._events_from, self._last_tip = 0, None

    def act(self, ep: EpisodeState) -> int:
        sim = ep.sim
        image = ep.observe()
        proposed = self.learner.servo.decide(image, sim.force_history())
        expert = int(self.labeller.label(sim, self._events_from, self._last_tip))
        use_expert = bool(self.mix_rng.random() < self.beta)
        self.images.append(np.asarray(image, np.uint8))
        self.labels.append(expert)
        self.executed_expert.append(use_expert)
        self._events_from, self._last_tip = len(sim.event_history()), np.asarray(sim.tip_xy(), float).copy()
        return expert if use_expert else int(proposed)

    @property
    def n_avoid(self) -> int:
        return self.learner.n_avoid

    def decisions(self) -> list[tuple[int, int]]:
        return self.learner.decisions()

    def episode_data(self) -> dict[str, np.ndarray]:
        """images (n, H, W) uint8, expert labels (n,), whether the expert's action was executed (n,)."""
        images = np.stack(self.images) if self.images else np.zeros((0, 1, 1), np.uint8)
        return {"images": images, "labels": np.asarray(self.labels, np.int64), "executed_expert": np.asarray(self.executed_expert, bool)}
