"""The guidewire in a phantom, on MuJoCo (model text: ``mjcf``): the robot's actions drive the
proximal carriage's slide and hinge servos; the operating force is the slide servo's force (N, +
while the robot pushes against resistance), sampled at 90 Hz with sensor noise. The slide's set point
never runs more than ``push_max_lag_mm`` ahead of (or behind) the carriage: a stalled push does not
wind the command up (the stall force stays about ``push_kp_n_m * push_max_lag_mm``) and a pull moves
the carriage back at once. ``inserted_mm`` is the robot's commanded advance (the sum of its actions).

Physics events, read from the simulated state at every force sample, give the force mode (never a
threshold on the operating force):
  - blocked: the robot pushes but the tip advances along the lumen (signed: a tip driven backwards
    does not advance) by less than ``block_ratio`` of the commanded advance over ``block_window_s``,
    with the J tip touching a wall or a plaque;
  - buckled: a shaft capsule inside the phantom stands more than ``buckle_tilt_deg`` off the axis of
    every lumen it lies in (both vessels at a junction) while the wire folds there (neighbouring
    capsules turn by more than ``buckle_fold_deg``) or the robot pushes without the tip advancing;
  - plaque: the J tip presses on a plaque with a normal force above ``plaque_force_n`` while pushing.

An action runs its robot-time duration rounded to whole physics steps (``ActionOutcome.duration_s``,
``time_s``: e.g. 68 steps of 1/270 s = 0.2519 s for a 0.25 s push), so ``time_s`` is the simulator's
clock. A reset starts the wire straight in the sheath with its J tip straightened (as it leaves a
sheath); the tip springs back to its J during an untimed settle.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from datasets.endovascular.actions import ACTIONS, PUSH, RobotSpeeds, action, action_duration_s
from datasets.endovascular.mjcf import MM, PhysicsConfig, build_mjcf
from datasets.endovascular.phantom import Phantom, off_route


@dataclass(frozen=True)
class StartState:
    """Where an episode starts: the wire's rotation (deg; 0 = the J tip bent towards +y, the left of
    the inlet's +x heading), an extra advance (mm) pushed in before the clock starts, and optionally a
    wrong branch (vessel index) the wire is first steered ``wrong_depth_mm`` into (case II(c))."""

    rotation_deg: float = 0.0
    advance_mm: float = 0.0
    wrong_branch: int | None = None
    wrong_depth_mm: float = 8.0


@dataclass
class ActionOutcome:
    """What one action did: the 90 Hz force samples (k,) N at ``time_s`` (k,) s, the physics events
    (k,) bool and their kinds (each (k,) bool), and the action's robot time ``duration_s``."""

    action: int
    force_n: np.ndarray
    events: np.ndarray
    time_s: np.ndarray
    duration_s: float
    kinds: dict[str, np.ndarray] = field(default_factory=dict)


EVENT_KINDS = ("blocked", "buckled", "plaque")


class GuidewireSim:
    """A guidewire in ``phantom`` driven by the robot (``dataset.physics`` / ``dataset.robot``)."""

    def __init__(self, phantom: Phantom, cfg_physics: Mapping[str, Any] | PhysicsConfig | None = None, seed: int = 0,
                 robot: Mapping[str, Any] | RobotSpeeds | None = None) -> None:
        self.phantom = phantom
        self.p = PhysicsConfig.from_config(cfg_physics)
        self.robot = RobotSpeeds.from_config(robot)
        self.seed = int(seed)
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(phantom, self.p))
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._slide = m.joint("slide").qposadr[0]
        self._twist = m.joint("twist").qposadr[0]
        self._a_push, self._a_rot = m.actuator("push").id, m.actuator("rotate").id
        carriage = m.body("carriage").id
        self._bodies = np.array([b for b in range(m.nbody) if _descends(m, b, carriage) and b != carriage])
        self._geoms = np.array([g for g in range(m.ngeom) if m.geom_bodyid[g] in set(self._bodies.tolist())])
        self._tip_geoms = set(self._geoms[-self.p.tip_bodies:].tolist())
        self._shaft_geoms = self._geoms[: self.p.shaft_bodies]
        self._plaque_geoms = {g for g in range(m.ngeom) if m.geom_contype[g] == 4}
        self._is_tip = np.isin(np.arange(m.ngeom), list(self._tip_geoms))        # (ngeom,) lookups of the contact geoms
        self._is_plaque = np.isin(np.arange(m.ngeom), list(self._plaque_geoms))
        self._last_len = float(2 * m.geom_size[self._geoms[-1], 1])
        self._dt = float(m.opt.timestep)
        self._window = max(2, int(round(self.p.block_window_s * self.p.sample_hz)))
        self._cf = np.zeros(6)
        self._cos_buckle = float(np.cos(np.deg2rad(self.p.buckle_tilt_deg)))
        self._cos_fold = float(np.cos(np.deg2rad(self.p.buckle_fold_deg)))
        self.reset()

    # ------------------------------------------------------------------ episode
    def reset(self, start: StartState | None = None) -> None:
        """Back to the start: the wire straight in the sheath with its tip at the phantom's start,
        turned by ``start.rotation_deg``; then the start's advance / wrong-branch entry (not timed)."""
        start = start or StartState()
        mujoco.mj_resetData(self.model, self.data)
        rot = np.deg2rad(start.rotation_deg)
        self.data.qpos[self._twist] = rot
        if self.p.straight_tip_start:                 # the J tip leaves the sheath straight and springs back to its J
            for b in self._bodies[-self.p.tip_bodies:]:
                adr = self.model.jnt_qposadr[self.model.body_jntadr[b]]
                q = self.model.body_quat[b]
                self.data.qpos[adr:adr + 4] = (q[0], -q[1], -q[2], -q[3])
        self.data.ctrl[self._a_rot] = rot
        self._cmd = np.array([0.0, rot])
        self._nominal = 0.0                           # the robot's commanded advance (m), the sum of the actions' steps
        mujoco.mj_forward(self.model, self.data)
        self._rng = np.random.default_rng([self.seed, 0xF0ACE])
        self._clear_clock()
        for _ in range(int(round(self.p.settle_s / self._dt))):
            mujoco.mj_step(self.model, self.data)
        for _ in range(int(round(max(start.advance_mm, 0.0) / ACTIONS[PUSH].advance_mm))):
            self.apply(PUSH)
        if start.wrong_branch is not None:
            from datasets.endovascular.planner import steer_into

            steer_into(self, int(start.wrong_branch), float(start.wrong_depth_mm))
        self._clear_clock()

    def _clear_clock(self) -> None:
        self.time_s = 0.0
        self._steps = 0
        self._forces: list[np.ndarray] = []
        self._events: list[np.ndarray] = []
        self._trail: deque = deque(maxlen=self._window + 1)
        self._tip_track: list[np.ndarray] = []

    # ------------------------------------------------------------------ actions
    def apply(self, action_index: int) -> ActionOutcome:
        """Run one action over its robot-time duration; the force samples that fall in it."""
        a = action(action_index)
        dur = action_duration_s(a, self.robot)
        n = max(self.p.steps_per_sample, int(round(dur / self._dt)))
        step = np.array([a.advance_mm * MM, np.deg2rad(a.rotate_deg)]) / n
        lag = self.p.push_max_lag_mm * MM
        pushing = a.advance_mm > 0
        forces, events, times, kinds = [], [], [], {k: [] for k in EVENT_KINDS}
        for _ in range(n):
            q = float(self.data.qpos[self._slide])     # the drive's set point stays within ``lag`` of the carriage:
            self._cmd = self._cmd + step               # a stalled carriage does not wind the command up, so a pull
            self._cmd[0] = min(max(self._cmd[0], q - lag), q + lag)   # starts from where the carriage is
            self._nominal += float(step[0])
            self.data.ctrl[self._a_push], self.data.ctrl[self._a_rot] = self._cmd
            mujoco.mj_step(self.model, self.data)
            self._steps += 1
            if self._steps % self.p.steps_per_sample == 0:
                f = float(self.data.actuator_force[self._a_push]) + self.p.force_noise_n * float(self._rng.standard_normal())
                ev = self._events_now(pushing)
                forces.append(f)
                times.append(self._steps * self._dt)
                for name in EVENT_KINDS:
                    kinds[name].append(ev[name])
                events.append(any(ev.values()))
                self._tip_track.append(self.tip_xy())
        self.time_s = self._steps * self._dt
        if not np.isfinite(self.data.qpos).all():
            raise FloatingPointError(f"guidewire physics diverged in phantom {self.phantom.id} at t={self.time_s:.2f} s "
                                     f"(dataset.physics: lower steps_per_sample's timestep or raise joint_armature)")
        out = ActionOutcome(int(action_index), np.asarray(forces, np.float32), np.asarray(events, bool), np.asarray(times),
                            n * self._dt, {k: np.asarray(v, bool) for k, v in kinds.items()})
        self._forces.append(out.force_n)
        self._events.append(out.events)
        return out

    # ------------------------------------------------------------------ physics events
    def _events_now(self, pushing: bool) -> dict[str, bool]:
        d = self.data
        tip = self.tip_xy()
        self._trail.append((tip, self._nominal))
        tip_contact, plaque_f = False, 0.0
        if d.ncon:
            # the contacts' geoms as arrays (one call, not a struct per contact); plaque forces only for
            # the tip's contacts with a plaque
            g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
            at_tip = self._is_tip[g1] | self._is_tip[g2]
            tip_contact = bool(at_tip.any())
            for i in np.flatnonzero(at_tip & (self._is_plaque[g1] | self._is_plaque[g2])):
                mujoco.mj_contactForce(self.model, d, int(i), self._cf)
                plaque_f += abs(float(self._cf[0]))
        stalled = False
        if pushing and len(self._trail) > self._window:
            (p0, c0), (p1, c1) = self._trail[0], self._trail[-1]
            cmd = (c1 - c0) / MM
            if cmd > 0.2:   # else not stalled, whatever the tip did (the lumen's tangent is not needed)
                _, _, tan = self.phantom.locate(p1[None])
                adv = max(0.0, float(np.dot(p1 - p0, tan[0])))   # signed: a tip driven backwards does not advance
                stalled = adv < self.p.block_ratio * cmd
        return {"blocked": bool(stalled and tip_contact), "buckled": self._buckled(stalled),
                "plaque": bool(pushing and plaque_f > self.p.plaque_force_n)}

    def _buckled(self, stalled: bool) -> bool:
        """Whether a shaft capsule inside the phantom stands off the axis of every lumen its midpoint
        lies in (at a junction: of both vessels) by more than ``buckle_tilt_deg`` while the wire folds
        there (a neighbour turns by more than ``buckle_fold_deg``) or the robot pushes without the tip
        advancing. The lumen axes are looked up only for the capsules that can decide it (all inside
        ones when stalled, else the inside ones at a fold): the same answer at a fraction of the cost."""
        nodes = self.data.xpos[self._bodies[: self.p.shaft_bodies + 1], :2] / MM
        mid = 0.5 * (nodes[:-1] + nodes[1:])
        inside = mid[:, 0] > 0.0
        if not inside.any():
            return False
        seg = nodes[1:] - nodes[:-1]
        if stalled:
            ask = inside
        else:
            u = seg / np.maximum(np.linalg.norm(seg, axis=1, keepdims=True), 1e-12)
            turn = np.einsum("ij,ij->i", u[:-1], u[1:]) < self._cos_fold       # (n-1,) fold between segments i, i+1
            fold = np.zeros(len(seg), bool)
            fold[:-1] |= turn
            fold[1:] |= turn
            ask = inside & fold
            if not ask.any():
                return False
        return bool(np.any(self.phantom.axis_alignment(mid[ask], seg[ask]) < self._cos_buckle))

    # ------------------------------------------------------------------ state
    def wire_xyz(self) -> np.ndarray:
        """Wire nodes (n, 3) mm from the carriage to the tip."""
        x = self.data.xpos[self._bodies]
        tip = x[-1] + self.data.xmat[self._bodies[-1]].reshape(3, 3)[:, 0] * self._last_len
        return np.vstack([x, tip]) / MM

    def wire_xy(self) -> np.ndarray:
        """Wire nodes (n, 2) mm in the phantom's plane."""
        return self.wire_xyz()[:, :2]

    def tip_xy(self) -> np.ndarray:
        """The tip (2,) mm."""
        x = self.data.xpos[self._bodies[-1]] + self.data.xmat[self._bodies[-1]].reshape(3, 3)[:, 0] * self._last_len
        return x[:2] / MM

    def tip_direction(self) -> np.ndarray:
        """Unit direction (2,) of the distal capsule in the plane (where the J tip points)."""
        v = self.data.xmat[self._bodies[-1]].reshape(3, 3)[:2, 0]
        return v / max(float(np.linalg.norm(v)), 1e-9)

    def tip_bend(self) -> float:
        """Signed in-plane bend (deg) of the J tip against the shaft just behind it (+: bent left)."""
        nodes = self.wire_xy()
        k = self.p.tip_bodies
        a = nodes[-k - 1] - nodes[-k - 2]
        b = self.tip_direction()
        return float(np.rad2deg(np.arctan2(a[0] * b[1] - a[1] * b[0], np.dot(a, b))))

    @property
    def rotation_deg(self) -> float:
        """The carriage's commanded rotation (deg)."""
        return float(np.rad2deg(self._cmd[1]))

    @property
    def inserted_mm(self) -> float:
        """The robot's commanded advance since the start (mm): the sum of the actions' advances."""
        return float(self._nominal / MM)

    def force_history(self) -> np.ndarray:
        """All 90 Hz force samples (K,) N since the clock started."""
        return np.concatenate(self._forces) if self._forces else np.zeros(0, np.float32)

    def event_history(self) -> np.ndarray:
        """The physics events (K,) bool of every force sample since the clock started."""
        return np.concatenate(self._events) if self._events else np.zeros(0, bool)

    def tip_track(self) -> np.ndarray:
        """The tip (K, 2) mm at every force sample since the clock started."""
        return np.asarray(self._tip_track).reshape(-1, 2)

    def reached_target(self, radius_mm: float | None = None) -> bool:
        """Whether the tip lies within ``radius_mm`` (default ``target_radius_mm``) of the target."""
        r = self.p.target_radius_mm if radius_mm is None else float(radius_mm)
        return bool(np.linalg.norm(self.tip_xy() - self.phantom.target) <= r)

    def in_wrong_branch(self) -> bool:
        """Whether the tip has left the route (a wrong branch, or past the route's turn)."""
        return off_route(self.phantom, self.tip_xy(), self.p.wrong_branch_margin_mm)


def _descends(m: mujoco.MjModel, b: int, ancestor: int) -> bool:
    while b > 0:
        if b == ancestor:
            return True
        b = int(m.body_parentid[b])
    return False
