"""The guidewire physics' action loop as it was before the per-action event pass (a sample-by-sample
reference for tests/datasets/endovascular/test_endovascular_physics.py): every 90 Hz sample's events from the state at that
sample, one lumen lookup and one buckling test per sample, kept in a deque of the last window's tips.
GuidewireSim.apply must give the same force samples, events, kinds, tips and states."""

from __future__ import annotations

from collections import deque

import mujoco
import numpy as np

from datasets.endovascular.actions import action, action_duration_s
from datasets.endovascular.mjcf import MM
from datasets.endovascular.physics import EVENT_KINDS, ActionOutcome, GuidewireSim


class SampleBySampleSim(GuidewireSim):
    """GuidewireSim with the reference action loop (the same model, reset and state accessors)."""

    def _clear_clock(self) -> None:
        super()._clear_clock()
        self._trail: deque = deque(maxlen=self._window + 1)
        self._tip_list: list[np.ndarray] = []

    def tip_track(self) -> np.ndarray:
        return np.asarray(self._tip_list).reshape(-1, 2)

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
                self._tip_list.append(self.tip_xy())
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

