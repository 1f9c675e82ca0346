"""The expert operator that demonstrates the tasks: it reads the state a surgeon reads (the tip and
its J bend in the image, the route's centre line, the force felt on the wire) and picks one of the
five actions.

  - branch choice by rotation: within ``lookahead_mm`` of a junction with a wrong branch, the J tip
    must bend towards the route's branch (away from the wrong one); it rotates until it does;
  - obstacle avoidance: when the wire is felt blocked (the physics events of the last push: tip
    blocked, buckled, pressing a plaque) and the tip did not advance by ``ADVANCING_MM`` along the
    route in it, it pushes on for ``react_after`` actions, then pulls back ``pullback_mm`` and rotates
    ``avoid_deg``, and steers for no branch until past the obstacle (a tip brushing a plaque while it
    advances past it is pushed on);
  - pull-back after a wrong branch: it pulls until the tip is upstream of the junction, then rotates
    and pushes again;
  - otherwise it pushes.

Five operator styles differ in look-ahead, the combined actions they use, the pull-back and
avoidance amounts, how soon they react to a blocked wire and how often they slip (a stray push or
rotation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.errors import UnknownNameError
from datasets.endovascular.actions import PULL, PULL_ROTATE, PUSH, PUSH_ROTATE, ROTATE, ROTATE_DEG, STEP_MM
from datasets.endovascular.phantom import Phantom, off_route, ostium_mm, path_centreline, route_to


@dataclass(frozen=True)
class Style:
    """One operator's habits (mm, deg, probability)."""

    name: str
    lookahead_mm: float
    combined: bool            # rotate while pushing (push_rotate) / pulling (pull_rotate) where it can
    pullback_mm: float
    avoid_deg: float
    slip: float
    react_after: int = 0      # pushes on for this many actions after first feeling the wire blocked


STYLES: dict[str, Style] = {s.name: s for s in (
    Style("steady", 12.0, False, 2.4, 120.0, 0.0, 1),
    Style("brisk", 8.0, True, 1.8, 150.0, 0.02, 2),
    Style("cautious", 16.0, False, 3.6, 180.0, 0.0, 0),
    Style("late", 6.0, True, 2.4, 90.0, 0.03, 3),
    Style("jittery", 10.0, False, 3.0, 150.0, 0.08, 1),
)}
PASS_MM = 10.0                # past a junction's ostium by this much (the J's length and more) before turning for the next
FREE_EVERY = 15              # rotations without the wanted J side before a pull frees the tip
MAX_TURNING = 60              # a full turn without finding the wanted side (walls flatten the J): push on a little
ADVANCING_MM = 0.3            # a push that moved the tip this far along the route was not blocked, whatever was felt
BEND_MIN_DEG = 25.0           # a J bend smaller than this in the image is (partly) out of plane: not yet usable


class ExpertPlanner:
    """An expert operator of ``style`` (one of STYLES) heading for the phantom's target, or for the
    far end of ``goal_vessel`` when given (to steer the wire into a branch, case II(c)'s start)."""

    def __init__(self, style: str = "steady", rng: np.random.Generator | None = None, goal_vessel: int | None = None) -> None:
        if style not in STYLES:
            raise UnknownNameError(f"unknown operator style '{style}'; valid: {', '.join(STYLES)}")
        self.style = STYLES[style]
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.goal_vessel = goal_vessel
        self._plan_for: str | None = None
        self.reset()

    def reset(self) -> None:
        self._queue: list[int] = []
        self._recovering = False
        self._seen_events = 0
        self._turning = 0             # rotations in a row while looking for the wanted J side
        self._aligning, self._last_bend = False, 0.0
        self._hold_until = -1
        self._felt = 0
        self._extra_turns = 0         # after a failed entry: a few more rotations past the wanted side (another approach)
        self._last_tip: np.ndarray | None = None

    # ------------------------------------------------------------------ route geometry
    def _prepare(self, ph: Phantom) -> None:
        if self._plan_for == ph.id:
            return
        self._plan_for = ph.id
        self.route = ph.route if self.goal_vessel is None else route_to(ph, self.goal_vessel)
        end = ph.target if self.goal_vessel is None else None
        self.cl = path_centreline(ph, self.route, ph.start, end)
        on = set(self.route)
        self._junctions = []            # (index on the centre line, desired J side there)
        for wi, w in enumerate(ph.vessels):
            if wi in on or w.parent not in on:
                continue
            jp = ph.vessels[w.parent].points[w.origin]
            j = int(np.argmin(np.linalg.norm(self.cl - jp, axis=1)))
            d_route = self.cl[min(j + 8, len(self.cl) - 1)] - self.cl[j]
            d_wrong = w.points[min(8, len(w.points) - 1)] - w.points[0]
            side = float(np.sign(d_wrong[0] * d_route[1] - d_wrong[1] * d_route[0]))
            zone = ostium_mm(ph, wi, float(ph.vessels[w.parent].radius[w.origin])) + PASS_MM
            self._junctions.append((j, side if side != 0 else 1.0, zone))
        for k, vi in enumerate(self.route[:-1]):         # the route turns off a vessel that runs on
            v, nxt = ph.vessels[vi], ph.vessels[self.route[k + 1]]
            if len(v.points) - nxt.origin < 8:
                continue
            j = int(np.argmin(np.linalg.norm(self.cl - v.points[nxt.origin], axis=1)))
            d_wrong = v.points[nxt.origin + 7] - v.points[nxt.origin]
            d_route = nxt.points[min(8, len(nxt.points) - 1)] - nxt.points[0]
            side = float(np.sign(d_wrong[0] * d_route[1] - d_wrong[1] * d_route[0]))
            zone = ostium_mm(ph, self.route[k + 1], float(nxt.radius[0])) + PASS_MM
            self._junctions.append((j, side if side != 0 else 1.0, zone))
        self._junctions.sort()

    def _index(self, tip: np.ndarray) -> int:
        return int(np.argmin(np.linalg.norm(self.cl - tip, axis=1)))

    def _advance_mm(self, before: np.ndarray, after: np.ndarray) -> float:
        """Signed advance (mm) of the tip from ``before`` to ``after`` (2,) along the route's centre line."""
        i = self._index(before)
        t = self.cl[min(i + 1, len(self.cl) - 1)] - self.cl[max(i - 1, 0)]
        return float(np.dot(after - before, t) / max(float(np.linalg.norm(t)), 1e-9))

    def desired_side(self, ph: Phantom, where: np.ndarray) -> float:
        """+1 / -1: the J side wanted at the next junction within the look-ahead of ``where`` (the J's
        base: it stays put while the tip sweeps round in a rotation); 0: no preference."""
        self._prepare(ph)
        i = self._index(where)
        ahead = int(round(self.style.lookahead_mm))
        passing = [side for j, side, zone in self._junctions if j - 3 <= i <= j + zone]
        if passing:                                    # the junction whose ostium the tip is passing ...
            return passing[-1]
        ahead_of = [side for j, side, _ in self._junctions if i < j <= i + ahead]
        return ahead_of[0] if ahead_of else 0.0        # ... else the next one within the look-ahead

    # ------------------------------------------------------------------ decisions
    def label(self, sim, events_from: int, last_tip: np.ndarray | None) -> int:
        """The memoryless expert's action for the current state of ``sim``: the decision state cleared
        (no queued avoid, no recovery in progress, no rotation count), what was felt limited to the last
        action (the physics events from sample ``events_from`` on, the tip's advance from ``last_tip``
        (2,) mm: what the force-mode recogniser and the image see too), and no slips. DAgger's labeller:
        it labels any state, also one off the expert's own path. With a style that pushes on after first
        feeling a block (``react_after`` >= 1, e.g. steady) the label of a felt block is PUSH: the avoiding
        manoeuvre is the servoing's (the force-mode recogniser's), never the action network's."""
        self.reset()
        self._seen_events = int(events_from)
        self._last_tip = None if last_tip is None else np.asarray(last_tip, float).copy()
        return self.act(sim, slips=False)

    def act(self, sim, slips: bool = True) -> int:
        """The next action index for the state of ``sim`` (a GuidewireSim); ``slips``: the style's stray actions."""
        ph = sim.phantom
        self._prepare(ph)
        ev = sim.event_history()
        felt = bool(ev[self._seen_events:].any())
        self._seen_events = len(ev)
        tip = sim.tip_xy()
        last, self._last_tip = self._last_tip, tip.copy()
        if felt and last is not None and self._advance_mm(last, tip) >= ADVANCING_MM:
            felt = False                               # the tip moves on past what it brushes: no obstacle to avoid
        if self._queue:
            return self._queue.pop(0)
        if slips and self.style.slip > 0 and self.rng.random() < self.style.slip:
            return int(self.rng.choice([PUSH, ROTATE]))
        base = sim.wire_xy()[-(int(sim.p.tip_bodies) + 1)]
        if felt and not self._recovering and self._felt < self.style.react_after:
            self._felt += 1                            # the operator pushes on a little before reacting
            return PUSH
        if felt and not self._recovering:
            self._felt = 0
            n_pull = max(1, int(round(self.style.pullback_mm / STEP_MM)))
            n_rot = max(1, int(round(self.style.avoid_deg / ROTATE_DEG)))
            self._queue = [PULL] * n_pull + [ROTATE] * n_rot
            self._hold_until = self._index(tip) + 4        # pass the obstacle before steering for a branch again
            return self._queue.pop(0)
        margin = float(getattr(sim.p, "wrong_branch_margin_mm", 3.0))
        if off_route(ph, tip, margin, self.route):
            self._recovering = True
            return PULL_ROTATE if self.style.combined and self.rng.random() < 0.3 else PULL
        side_wanted = self.desired_side(ph, base) if self._index(base) >= self._hold_until else 0.0
        if self._recovering:
            i = self._index(tip)
            upstream = all(i < j - 2 for j, _, _ in self._junctions if abs(i - j) < 12)
            if not upstream:
                return PULL
            self._recovering = False
            self._turning = 0
            self._extra_turns = int(self.rng.integers(0, 5))
        bend = sim.tip_bend()
        side = float(np.sign(bend)) if abs(bend) >= BEND_MIN_DEG else 0.0
        if side_wanted != 0 and self._turning < MAX_TURNING:
            i = self._index(tip)
            far = all(j - i > 4 for j, _, _ in self._junctions if j >= i - 3)
            if side != side_wanted:                   # rotate until the J bends the wanted way ...
                self._turning += 1
                if self._turning % FREE_EVERY == 0:   # the walls hold the tip: pull it free a little
                    return PULL
                self._aligning, self._last_bend = True, abs(bend)
                return PUSH_ROTATE if (self.style.combined and far) else ROTATE
            if self._aligning and abs(bend) > self._last_bend + 0.5:   # ... and on while it comes further into the plane
                self._turning += 1
                self._last_bend = abs(bend)
                return ROTATE
            self._aligning = False
        if side_wanted != 0 and self._extra_turns > 0:
            self._extra_turns -= 1
            return ROTATE
        self._turning = 0 if side == side_wanted or side_wanted == 0 else self._turning - 6
        return PUSH


def steer_into(sim, vessel: int, depth_mm: float = 8.0, max_actions: int = 240) -> bool:
    """Drive the wire of ``sim`` along the way to the far end of ``vessel`` (a wrong turn of the
    phantom's route) until the tip is off the route by ``depth_mm`` (a scripted set-up: case II(c)'s
    start in a wrong branch); whether it got there."""
    ph = sim.phantom
    planner = ExpertPlanner("steady", np.random.default_rng(sim.seed), goal_vessel=vessel)
    for _ in range(max_actions):
        if ph.vessel_of(sim.tip_xy()) == vessel and off_route(ph, sim.tip_xy(), depth_mm):
            return True
        sim.apply(planner.act(sim))
    return False
