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
        self.model = compiled_model(phantom, self.p)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._slide = m.joint("slide").qposadr[0]
        self._twist = m.joint("twist").qposadr[0]
        self._a_push, self._a_rot = m.actuator("push").id, m.actuator("rotate").id
        carriage = m.body("carriage").id
        self._bodies = np.array([b for b in range(m.nbody) if _descends(m, b, carriage) and b != carriage])
        self._geoms = np.flatnonzero(np.isin(m.geom_bodyid, self._bodies))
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
        self._tip_chunks: list[np.ndarray] = []
        self._trail_tip, self._trail_nom = np.zeros((0, 2)), np.zeros(0)   # the last window's tips / advances

    # ------------------------------------------------------------------ actions
    def apply(self, action_index: int) -> ActionOutcome:
        """Run one action over its robot-time duration; the force samples that fall in it. The state
        each event needs is recorded at every sample (tip, commanded advance, shaft nodes, tip contact,
        plaque force); the events of all the action's samples are then computed at once
        (``_sample_events``: the same answers as a test per sample, tests/reference_guidewire.py)."""
        a = action(action_index)
        dur = action_duration_s(a, self.robot)
        n = max(self.p.steps_per_sample, int(round(dur / self._dt)))
        step = np.array([a.advance_mm * MM, np.deg2rad(a.rotate_deg)]) / n
        s_push, s_rot = float(step[0]), float(step[1])
        lag = self.p.push_max_lag_mm * MM
        pushing = a.advance_mm > 0
        m, d = self.model, self.data
        qpos, ctrl, act_force, xpos, xmat = d.qpos, d.ctrl, d.actuator_force, d.xpos, d.xmat
        slide, a_push, a_rot, last = self._slide, self._a_push, self._a_rot, self._bodies[-1]
        shaft = self._bodies[: self.p.shaft_bodies + 1]
        sps = self.p.steps_per_sample
        first = sps - self._steps % sps                 # the step (1-based) of this action's first force sample
        k = 0 if n < first else (n - first) // sps + 1  # force samples in this action
        force, nominal, plaque_f = np.empty(k), np.empty(k), np.zeros(k)
        tip_contact = np.zeros(k, bool)
        tip_pos, tip_axis, nodes = np.empty((k, 2)), np.empty((k, 2)), np.empty((k, len(shaft), 2))
        c_push, c_rot = float(self._cmd[0]), float(self._cmd[1])
        j, next_sample = 0, first
        for i in range(1, n + 1):
            q = float(qpos[slide])                       # the drive's set point stays within ``lag`` of the carriage:
            c_push = min(max(c_push + s_push, q - lag), q + lag)   # a stalled carriage does not wind the command
            c_rot += s_rot                                         # up, so a pull starts from where the carriage is
            self._nominal += s_push
            ctrl[a_push], ctrl[a_rot] = c_push, c_rot
            mujoco.mj_step(m, d)
            if i == next_sample:
                force[j] = act_force[a_push]
                nominal[j] = self._nominal
                tip_pos[j] = xpos[last, :2]
                tip_axis[j] = xmat[last, 0], xmat[last, 3]
                nodes[j] = xpos[shaft, :2]
                tip_contact[j], plaque_f[j] = self._tip_contacts()
                j, next_sample = j + 1, next_sample + sps
        self._cmd = np.array([c_push, c_rot])
        times = (self._steps + first + sps * np.arange(k)) * self._dt
        self._steps += n
        self.time_s = self._steps * self._dt
        if not np.isfinite(self.data.qpos).all():
            raise FloatingPointError(f"guidewire physics diverged in phantom {self.phantom.id} at t={self.time_s:.2f} s "
                                     f"(dataset.physics: lower steps_per_sample's timestep or raise joint_armature)")
        force = force + self.p.force_noise_n * self._rng.standard_normal(k)
        tips = (tip_pos + tip_axis * self._last_len) / MM
        kinds = self._sample_events(pushing, tips, nominal, nodes / MM, tip_contact, plaque_f)
        events = kinds["blocked"] | kinds["buckled"] | kinds["plaque"]
        out = ActionOutcome(int(action_index), force.astype(np.float32), events, times, n * self._dt, kinds)
        self._forces.append(out.force_n)
        self._events.append(out.events)
        self._tip_chunks.append(tips)
        return out

    # ------------------------------------------------------------------ physics events
    def _tip_contacts(self) -> tuple[bool, float]:
        """Now: whether the J tip touches anything, and the normal force (N) of its contacts with a plaque."""
        d = self.data
        if not d.ncon:
            return False, 0.0
        # the contacts' geoms as arrays (one call, not a struct per contact); plaque forces only for
        # the tip's contacts with a plaque
        g1, g2 = d.contact.geom1[: d.ncon], d.contact.geom2[: d.ncon]
        at_tip = self._is_tip[g1] | self._is_tip[g2]
        plaque_f = 0.0
        for i in np.flatnonzero(at_tip & (self._is_plaque[g1] | self._is_plaque[g2])):
            mujoco.mj_contactForce(self.model, d, int(i), self._cf)
            plaque_f += abs(float(self._cf[0]))
        return bool(at_tip.any()), plaque_f

    def _sample_events(self, pushing: bool, tips: np.ndarray, nominal: np.ndarray, nodes: np.ndarray,
                       tip_contact: np.ndarray, plaque_f: np.ndarray) -> dict[str, np.ndarray]:
        """The event kinds (each (k,) bool) of an action's k samples from their tips (k, 2) mm, commanded
        advances (k,) m, shaft nodes (k, n + 1, 2) mm, tip contacts (k,) and plaque forces (k,) N. The
        stall test compares each sample with the one ``block_window_s`` before it (in this action or the
        previous ones since the clock started: the trail)."""
        k = len(tips)
        all_tips, all_nom = np.concatenate([self._trail_tip, tips]), np.concatenate([self._trail_nom, nominal])
        back = len(self._trail_nom)                       # samples of the trail before this action's first
        stalled = np.zeros(k, bool)
        if pushing:
            now = back + np.arange(k)
            then = now - self._window                     # the sample a window before (none in the first window)
            cmd = np.where(then >= 0, (all_nom[now] - all_nom[np.maximum(then, 0)]) / MM, 0.0)
            ask = np.flatnonzero(cmd > 0.2)               # else not stalled, whatever the tip did
            if len(ask):
                p1, p0 = all_tips[now[ask]], all_tips[then[ask]]
                _, _, tan = self.phantom.locate(p1)
                for r, i in enumerate(ask):               # signed: a tip driven backwards does not advance
                    adv = max(0.0, float(np.dot(p1[r] - p0[r], tan[r])))
                    stalled[i] = adv < self.p.block_ratio * cmd[i]
        keep = min(self._window, len(all_nom))
        self._trail_tip, self._trail_nom = all_tips[len(all_nom) - keep:], all_nom[len(all_nom) - keep:]
        return {"blocked": stalled & tip_contact, "buckled": self._buckled(nodes, stalled),
                "plaque": (plaque_f > self.p.plaque_force_n) if pushing else np.zeros(k, bool)}

    def _buckled(self, nodes: np.ndarray, stalled: np.ndarray) -> np.ndarray:
        """For k samples' shaft nodes (k, n + 1, 2) mm: whether a shaft capsule inside the phantom
        stands off the axis of every lumen its midpoint lies in (at a junction: of both vessels) by
        more than ``buckle_tilt_deg`` while the wire folds there (a neighbour turns by more than
        ``buckle_fold_deg``) or the robot pushes without the tip advancing (``stalled`` (k,)). The
        lumen axes are looked up only for the capsules that can decide it (all inside ones when
        stalled, else the inside ones at a fold): the same answer at a fraction of the cost."""
        k = len(nodes)
        mid = 0.5 * (nodes[:, :-1] + nodes[:, 1:])        # (k, n, 2)
        inside = mid[:, :, 0] > 0.0
        seg = nodes[:, 1:] - nodes[:, :-1]
        u = seg / np.maximum(np.linalg.norm(seg, axis=2, keepdims=True), 1e-12)
        turn = np.einsum("kij,kij->ki", u[:, :-1], u[:, 1:]) < self._cos_fold   # (k, n-1) fold between i, i+1
        fold = np.zeros(inside.shape, bool)
        fold[:, :-1] |= turn
        fold[:, 1:] |= turn
        ask = inside & (fold | stalled[:, None])
        out = np.zeros(k, bool)
        s, c = np.nonzero(ask)
        if len(s):
            off = self.phantom.axis_alignment(mid[s, c], seg[s, c]) < self._cos_buckle
            out[s[off]] = True
        return out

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
        return np.concatenate(self._tip_chunks) if self._tip_chunks else np.zeros((0, 2))

    def reached_target(self, radius_mm: float | None = None) -> bool:
        """Whether the tip lies within ``radius_mm`` (default ``target_radius_mm``) of the target."""
        r = self.p.target_radius_mm if radius_mm is None else float(radius_mm)
        return bool(np.linalg.norm(self.tip_xy() - self.phantom.target) <= r)

    def in_wrong_branch(self) -> bool:
        """Whether the tip has left the route (a wrong branch, or past the route's turn)."""
        return off_route(self.phantom, self.tip_xy(), self.p.wrong_branch_margin_mm)


_MODELS: dict[tuple[int, PhysicsConfig], tuple[Phantom, mujoco.MjModel]] = {}
_MODELS_KEPT = 64


def compiled_model(phantom: Phantom, p: PhysicsConfig) -> mujoco.MjModel:
    """The compiled MuJoCo model of ``phantom`` at the physics ``p``, built once per process and phantom
    object (the closed loop's episodes on a test phantom share it; each sim has its own MjData, and
    nothing writes to the model). The cache holds the phantom, so its id is not reused while cached."""
    key = (id(phantom), p)
    hit = _MODELS.get(key)
    if hit is not None and hit[0] is phantom:
        return hit[1]
    model = mujoco.MjModel.from_xml_string(build_mjcf(phantom, p))
    if len(_MODELS) >= _MODELS_KEPT:
        _MODELS.pop(next(iter(_MODELS)))
    _MODELS[key] = (phantom, model)
    return model


def _descends(m: mujoco.MjModel, b: int, ancestor: int) -> bool:
    while b > 0:
        if b == ancestor:
            return True
        b = int(m.body_parentid[b])
    return False
