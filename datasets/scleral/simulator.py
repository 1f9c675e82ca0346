"""Vessel-following simulator of robot-assisted retinal surgery with an FBG force-sensing tool.

Causal chain (no label is painted into the input):

1. A trial plan: insert the tool (2-3 s), adjust the eye for the view (3-5 s), follow one vessel
   out to the periphery and back, retract (2 s).
2. A user (``UserProfile``) moves the tool: progress speed along the vessel with fluctuations,
   a pivot misalignment at the sclerotomy port (Ornstein-Uhlenbeck), occasional lapses in which
   the misalignment drifts, physiological tremor (8-12 Hz). How misoperations arise (``Behaviour``):
   the lapse hazard grows with fatigue and with a fast move, and the pivot creeps slowly while the
   eye is held rotated towards a peripheral target (poor kinesthetic feedback), so force builds up
   over the outward stroke; ``Behaviour()`` (preset ``memoryless``) is the former constant-hazard user.
3. Scleral force = the force that rotates the eye in its socket (stiffness and damping; peripheral
   vessel points need more rotation) + the port's reaction to the misalignment (stiffness and
   damping). Forces above ~160 mN arise where a lapse or a fast move meets a peripheral target.
4. The user notices large port deformation under the microscope after a latency and corrects;
   a warning (auditory feedback) is heard after the reaction time (~250 ms) and makes the user slow
   down, back off along the vessel and re-centre the pivot. Alarms cost something
   (``AlarmResponse``): after backing off the user pauses before resuming, and an alarm the user
   judged false (``AlarmJudge``: no unsafe deformation and no force rising towards it) lowers the probability of heeding the next one.
5. The FBG tool: Eq. 6 wavelength shifts at both segments (port-to-segment distance changes with
   insertion depth) + temperature common mode with per-fibre mismatch + white noise; the measured
   force is Eq. 5-7 of those shifts.

``VesselFollowingTrial.step(warning)`` advances one 5 ms sample, so the same simulator serves the
open-loop data set and the closed-loop replay of conditions C0-C3.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from core.errors import ConfigError
from datasets.scleral.fbg import FBGCalibration, force_from_shifts, forward_shifts


@dataclass(frozen=True)
class UserProfile:
    """Behaviour of one simulated user. Speeds in mm/s, distances in mm, forces in mN, times in s."""

    user: str
    skill: str
    speed_mm_s: float
    speed_var: float
    align_sigma_mm: float
    align_tau_s: float
    lapse_rate_hz: float
    lapse_speed_mm_s: float
    lapse_dur_s: float
    tremor_mm: float
    perceive_mN: float
    perceive_latency_s: float
    reaction_s: float = 0.25
    peak_scale: float = 1.0


# U0 is the training user (the paper trains on one user's 50 trials); U1-U5 are the validation users.
USERS: dict[str, UserProfile] = {
    "U0": UserProfile("U0", "intermediate", 0.9, 0.35, 0.55, 1.2, 0.20, 1.6, 0.9, 0.020, 175, 0.40),
    "U1": UserProfile("U1", "expert", 0.8, 0.25, 0.45, 1.0, 0.14, 1.4, 0.8, 0.012, 165, 0.35),
    "U2": UserProfile("U2", "intermediate", 1.0, 0.35, 0.60, 1.2, 0.22, 1.7, 0.9, 0.020, 180, 0.40),
    "U3": UserProfile("U3", "novice", 1.2, 0.45, 0.70, 1.5, 0.30, 2.0, 1.0, 0.030, 190, 0.50),
    "U4": UserProfile("U4", "novice", 1.1, 0.50, 0.75, 1.4, 0.26, 1.9, 1.1, 0.035, 195, 0.55, peak_scale=1.05),
    "U5": UserProfile("U5", "intermediate", 0.9, 0.30, 0.55, 1.1, 0.18, 1.5, 0.9, 0.018, 170, 0.40, peak_scale=1.08),
}


@dataclass(frozen=True)
class Behaviour:
    """How the user's misoperations arise, the factors the paper names ("physiological hand tremor,
    fatigue, poor kinesthetic feedback, ... could potentially lead to surgeon's misoperations";
    "mis-operations caused by the deficiency of skills or fatigue"; the cautious user reacts by
    "reducing manipulation speed ... moving the tool toward the tissue recovery direction").

    - ``fatigue_per_min``: the lapse hazard grows by this fraction per minute of task time (adjust
      and follow phases), hazard x (1 + fatigue_per_min x t / 60);
    - ``speed_exponent``: hazard x (v / v_user) ** speed_exponent, v the current progress speed along
      the vessel: a fast move invites a lapse (0: speed does not matter);
    - ``creep_mm_s_per_deg``, ``creep_free_deg``, ``creep_tau_s``: poor kinesthetic feedback. While
      the eye is held rotated beyond ``creep_free_deg`` (a peripheral vessel point), the pivot creeps
      in the rotation direction at ``creep_mm_s_per_deg`` per degree of excess (mm/s per deg), a
      leaky state (time constant ``creep_tau_s`` s) that the user re-centres only when cautious or
      correcting: a slow drift that builds force up over seconds, where a lapse's drift is abrupt;
    - ``hazard_scale``: the lapse hazard x this, so that the trials' unsafe-event rate stays the
      users' (``tests/datasets/scleral/test_scleral_behaviour.py`` checks the rates against the paper's).

    All zero (``BEHAVIOURS["memoryless"]``): the former user, memoryless lapses only.
    """

    fatigue_per_min: float = 0.0
    speed_exponent: float = 0.0
    creep_mm_s_per_deg: float = 0.0
    creep_free_deg: float = 4.0
    creep_tau_s: float = 4.0
    hazard_scale: float = 1.0

    def hazard_factor(self, active_s: float, speed_ratio: float) -> float:
        """Multiplier of the user's lapse hazard after ``active_s`` s of task at ``speed_ratio`` x
        the user's own progress speed."""
        f = self.hazard_scale * (1.0 + self.fatigue_per_min * active_s / 60.0)
        if self.speed_exponent:
            f *= max(speed_ratio, 0.0) ** self.speed_exponent
        return f


# named sets of mechanisms (``dataset.simulate.behaviour.preset``); fields given beside the preset override it
BEHAVIOURS: dict[str, Behaviour] = {
    "memoryless": Behaviour(),
    "paper": Behaviour(fatigue_per_min=1.0, speed_exponent=2.0, creep_mm_s_per_deg=0.10, creep_free_deg=3.0,
                       creep_tau_s=4.0, hazard_scale=0.45),
}


def behaviour_from_config(cfg) -> Behaviour:
    """``Behaviour`` of a ``{preset: name, <field>: value, ...}`` mapping (None: the ``paper`` preset)."""
    if cfg is None:
        return BEHAVIOURS["paper"]
    d = dict(cfg)
    preset = d.pop("preset", "paper")
    if preset not in BEHAVIOURS:
        raise ConfigError(f"dataset.simulate.behaviour.preset: unknown {preset!r}; valid: {sorted(BEHAVIOURS)}")
    fields = set(Behaviour.__dataclass_fields__)
    unknown = sorted(set(d) - fields)
    if unknown:
        raise ConfigError(f"dataset.simulate.behaviour: unknown fields {unknown}; valid: {sorted(fields)}")
    return replace(BEHAVIOURS[preset], **{k: float(v) for k, v in d.items()})


@dataclass(frozen=True)
class EyePhysics:
    """Eye-in-socket and sclerotomy-port mechanics and the tool geometry."""

    sample_rate_hz: float = 200.0
    eye_stiffness_mN_per_deg: float = 24.0
    eye_damping_mNs_per_deg: float = 2.5
    eye_tau_s: float = 0.35
    port_stiffness_mN_per_mm: float = 60.0
    port_damping_mNs_per_mm: float = 4.0
    insertion_depth_mm: float = 12.0
    port_to_segment_one_min_mm: float = 3.0
    fbg_noise_pm: float = 1.85
    thermal_pm_per_degc: float = 10.0
    thermal_drift_degc_per_sqrt_s: float = 0.05
    fibre_thermal_mismatch: float = 0.02
    caution_hold_s: float = 0.5
    correct_hold_s: float = 0.6


@dataclass(frozen=True)
class AlarmResponse:
    """How the user responds to the auditory warning; times in s, forces in mN. The defaults are the
    cost-free, always-heeding user of the open-loop data; the replay study sets the costs.

    - ``pause_s``: after backing off for a heeded alarm the user stops this long before resuming
      (re-orienting in the view), so every heeded alarm, true or false, costs task time.
    - compliance by probability matching (users heed an alarm about as often as recent alarms were
      genuine; Bliss et al. 1995, the "cry-wolf" effect): an alarm onset is heeded with probability
      (``trust_prior`` + genuine) / (``trust_prior`` + genuine + false) over the alarms judged in the
      last ``memory_s``.
    - a warning that rises again within ``rearm_s`` of stopping (an instantaneous threshold chattering on
      sensor noise) continues the same alarm: one heed-or-ignore decision and one judgement, as one alarm
      is counted in the rate matching (``dataset.events.merge_gap_ms``); 0: every rise is a new alarm.
    - an alarm is judged genuine or false by ``AlarmJudge`` from what the user can see, by one rule for
      every warning source (nothing in it depends on the level or the model that raised the alarm):
      genuine when the perceived force (the port deformation, seen after the perception latency)
      reaches the unsafe level ``unsafe_mN`` from the onset until ``judge_window_s`` after the alarm
      stops, or when, within ``cue_window_s`` after the onset is heard, the perceived force was rising
      towards it: its slope over the last ``slope_s``, projected ``projection_s`` ahead, reaches
      ``unsafe_mN``. Since the perception latency exceeds the reaction time, what the user sees in the
      cue window is the force around the alarm, before the user's own back-off: a working early warning
      (the force rising fast towards the level, averted by the back-off) is judged genuine, an alarm
      with the force flat or falling and no unsafe deformation after it is judged false, whether it
      came from a predictor far below the level or from an instantaneous threshold near it.
      (The former rule, perceived force above 0.8 x the unsafe level, judged every alarm of a threshold
      at or above that level genuine by construction and a working early warning false.)
    """

    pause_s: float = 0.0
    trust_prior: float = float("inf")  # inf: always heed
    memory_s: float = 30.0
    unsafe_mN: float = 160.0
    judge_window_s: float = 1.0
    cue_window_s: float = 0.4
    slope_s: float = 0.2
    projection_s: float = 0.5
    rearm_s: float = 0.0


class AlarmJudge:
    """Judges each alarm genuine or false from the force the user perceives (``AlarmResponse``).

    ``step(onset, heard, seen_mN, now_s)`` is called once per sample (``dt`` s) with: whether a new
    alarm is heard from this sample on, whether a warning is heard, the perceived |F| (mN) and the time
    (s); closed judgements are appended to ``judged`` as (time judged s, genuine).
    """

    def __init__(self, response: AlarmResponse, dt: float) -> None:
        self.r, self.dt = response, dt
        self._hist: deque[float] = deque(maxlen=max(1, int(round(response.slope_s / dt))) + 1)
        self._running = False
        self._genuine = False
        self._cue_until = -1.0
        self._judge_until = float("inf")
        self.judged: list[tuple[float, bool]] = []

    def slope(self) -> float:
        """Slope (mN/s) of the perceived force over the last ``slope_s`` (0 until that much is seen)."""
        h = self._hist
        return (h[-1] - h[0]) / ((len(h) - 1) * self.dt) if len(h) == h.maxlen else 0.0

    def step(self, onset: bool, heard: bool, seen_mN: float, now_s: float) -> None:
        r = self.r
        self._hist.append(float(seen_mN))
        if onset:
            if self._running:  # the previous alarm's judgement ends here
                self._close(now_s)
            self._running, self._genuine = True, False
            self._cue_until, self._judge_until = now_s + r.cue_window_s, float("inf")
        if not self._running:
            return
        if seen_mN >= r.unsafe_mN:
            self._genuine = True
        if now_s <= self._cue_until and seen_mN + self.slope() * r.projection_s >= r.unsafe_mN:
            self._genuine = True
        if heard:
            self._judge_until = float("inf")
        elif math.isinf(self._judge_until):
            self._judge_until = now_s + r.judge_window_s
        elif now_s >= self._judge_until:
            self._close(now_s)

    def _close(self, now_s: float) -> None:
        self.judged.append((now_s, self._genuine))
        self._running = False


@dataclass(frozen=True)
class TrialPlan:
    """Random but fixed features of one trial (drawn from its seed)."""

    insert_s: float
    adjust_s: float
    retract_s: float
    view_deg: tuple[float, float]
    vessel_dir: tuple[float, float]
    peak_deg: float
    vessel_mm: float
    wiggle: float
    wiggle_phase: float
    tremor_hz: float

    @classmethod
    def draw(cls, rng: np.random.Generator, user: UserProfile, max_rotation_deg: float = 5.8) -> "TrialPlan":
        """``max_rotation_deg``: vessels are chosen so that following them needs at most this eye
        rotation (with the default stiffness, ~140 mN of socket force): the task itself is feasible
        without unsafe force, and unsafe force comes from how it is done."""
        a = rng.uniform(0, 2 * math.pi)
        b = rng.uniform(0, 2 * math.pi)
        view = rng.uniform(1.0, 2.5)
        vx, vy = view * math.cos(a), view * math.sin(a)
        peak = rng.uniform(3.0, 5.2) * user.peak_scale
        # largest peak along the vessel direction that keeps |view + peak * dir| <= max_rotation_deg
        proj = vx * math.cos(b) + vy * math.sin(b)
        reach = -proj + math.sqrt(max(0.0, proj**2 - view**2 + max_rotation_deg**2))
        peak = min(peak, reach)
        return cls(
            insert_s=rng.uniform(2.0, 3.0),
            adjust_s=rng.uniform(3.0, 5.0),
            retract_s=2.0,
            view_deg=(vx, vy),
            vessel_dir=(math.cos(b), math.sin(b)),
            peak_deg=peak,
            vessel_mm=rng.uniform(6.0, 11.0),
            wiggle=rng.uniform(0.1, 0.35),
            wiggle_phase=rng.uniform(0, 2 * math.pi),
            tremor_hz=rng.uniform(8.0, 12.0),
        )


class VesselFollowingTrial:
    """One trial, advanced one sample at a time by ``step(warning)``.

    ``step`` returns the measured scleral force (Fx, Fy) in mN of the new sample; the full record
    (time, force, fbg, force_true, depth) is available from ``record()`` once ``done``.
    """

    def __init__(
        self,
        user: UserProfile,
        seed: int,
        physics: EyePhysics | None = None,
        calibration: FBGCalibration | None = None,
        max_duration_s: float = 120.0,
        response: AlarmResponse | None = None,
        behaviour: Behaviour | None = None,
    ) -> None:
        self.user = user
        self.behaviour = behaviour or BEHAVIOURS["paper"]
        self.response = response or AlarmResponse()
        self._alarm_rng = np.random.default_rng([seed, 0xA1A])  # own stream: the trial's draws do not depend on the alarms
        self._heard_prev = False
        self._heard_last_s = -math.inf  # last time a warning was heard
        self._heeding = False
        self._pause_left = 0.0
        self.alarms_heard = 0
        self.alarms_heeded = 0
        self.phys = physics or EyePhysics()
        self.cal = calibration or FBGCalibration()
        rng = np.random.default_rng(seed)
        self.plan = TrialPlan.draw(rng, user)
        self.dt = 1.0 / self.phys.sample_rate_hz
        self.judge = AlarmJudge(self.response, self.dt)
        n_max = int(max_duration_s * self.phys.sample_rate_hz)
        self._noise = rng.standard_normal((n_max, 4))
        self._u = rng.random((n_max, 2))
        self._fbg_noise = rng.normal(0.0, self.phys.fbg_noise_pm, (n_max, 2, 3))
        self._temp = np.cumsum(rng.normal(0.0, self.phys.thermal_drift_degc_per_sqrt_s * math.sqrt(self.dt), n_max))
        self._mismatch = 1.0 + self.phys.fibre_thermal_mismatch * rng.standard_normal((2, 3))
        self._tremor_phase = rng.uniform(0, 2 * math.pi, 2)
        self._w_meas = _measurement_matrix(self.cal)
        self.n_max = n_max
        self.k = 0
        self.s = 0.0  # progress along the vessel, 0 -> 1 out, 1 -> 2 back
        self.v = user.speed_mm_s
        self.ex = self.ey = 0.0  # pivot misalignment at the port (mm), creep included
        self.cx = self.cy = 0.0  # the slow creep part of it (mm, ``Behaviour``)
        self.active_s = 0.0  # task time so far (adjust + follow, s): fatigue
        self.hx = self.hy = 0.0  # hand velocity driving the misalignment (mm/s)
        self.thx, self.thy = 0.0, 0.0  # eye rotation (deg)
        self.lapse_left = 0.0
        self.lapse_dx = self.lapse_dy = 0.0
        self.caution_left = 0.0
        self.correct_left = 0.0
        self.depth = 0.0
        self.phase = "insert"
        self.phase_t = 0.0
        self.done = False
        self._warn = deque([False] * (int(round(user.reaction_s / self.dt)) + 1), maxlen=int(round(user.reaction_s / self.dt)) + 1)
        lat = int(round(user.perceive_latency_s / self.dt)) + 1
        self._seen = deque([0.0] * lat, maxlen=lat)
        self._rows: list[tuple] = []
        self._last_fmag = 0.0

    # -- one sample -------------------------------------------------------------------------
    def step(self, warning: bool = False) -> np.ndarray:
        """Advance one sample given the warning currently sounding; return measured (Fx, Fy) mN."""
        if self.done:
            raise RuntimeError("trial is finished")
        u, p, dt, k = self.user, self.phys, self.dt, self.k
        n = self._noise[k]
        self._warn.append(bool(warning))
        self._seen.append(self._last_fmag)
        if self._respond(self._warn[0], self._seen[0], k * dt):
            self.caution_left = p.caution_hold_s
        if self._seen[0] > u.perceive_mN:
            self.correct_left = p.correct_hold_s
        cautious = self.caution_left > 0
        correcting = self.correct_left > 0
        self.caution_left = max(0.0, self.caution_left - dt)
        self.correct_left = max(0.0, self.correct_left - dt)
        if cautious and self.caution_left == 0.0:  # the back-off ends: pause before resuming
            self._pause_left = self.response.pause_s
        paused = self._pause_left > 0 and not cautious
        self._pause_left = max(0.0, self._pause_left - dt) if paused else self._pause_left

        # progress speed (OU around the user's speed)
        tau_v = 1.5
        self.v += -(self.v - u.speed_mm_s) / tau_v * dt + u.speed_mm_s * u.speed_var * math.sqrt(2 * dt / tau_v) * n[0]
        v_eff = max(self.v, 0.1 * u.speed_mm_s)
        if cautious:
            v_eff = -0.25 * u.speed_mm_s
        elif correcting:
            v_eff *= 0.4
        if paused and not correcting:
            v_eff = 0.0

        # lapses: the pivot drifts, mostly in the direction the eye is being rotated
        active = self.phase in ("adjust", "follow")
        b = self.behaviour
        if active:
            self.active_s += dt
        hazard = u.lapse_rate_hz * b.hazard_factor(self.active_s, v_eff / u.speed_mm_s if self.phase == "follow" else 1.0)
        if active and self.lapse_left <= 0 and self._u[k, 0] < hazard * dt:
            self.lapse_left = u.lapse_dur_s * (0.5 + self._u[k, 1])
            tx, ty = self._target()
            norm = math.hypot(tx, ty)
            if norm > 1e-6 and n[3] > -0.5:
                self.lapse_dx, self.lapse_dy = tx / norm, ty / norm
            else:
                ang = 2 * math.pi * self._u[k, 1]
                self.lapse_dx, self.lapse_dy = math.cos(ang), math.sin(ang)
        if cautious or correcting:
            self.lapse_left = 0.0
        drift = u.lapse_speed_mm_s if self.lapse_left > 0 else 0.0
        lapse_now = self.lapse_left if drift else 0.0  # lapse time left at this sample (s), recorded as hidden state
        self.lapse_left -= dt

        # pivot misalignment: a leaky integral of a smooth (OU) hand velocity, so it is smooth too;
        # re-centred quickly when cautious or correcting
        tau_h = 0.3
        sigma_h = u.align_sigma_mm * math.sqrt((tau_h + u.align_tau_s) / (u.align_tau_s**2 * tau_h))
        kick = sigma_h * math.sqrt(2 * dt / tau_h)
        self.hx += -self.hx / tau_h * dt + kick * n[1]
        self.hy += -self.hy / tau_h * dt + kick * n[2]
        tau_e = 0.15 if cautious else (0.25 if correcting else u.align_tau_s)
        if cautious or correcting:
            self.hx *= 1.0 - dt / 0.1
            self.hy *= 1.0 - dt / 0.1
        # creep (Behaviour): beyond creep_free_deg of eye rotation the pivot creeps outwards, slowly
        dcx, dcy = self._creep_velocity(cautious or correcting)
        self.cx += dcx * dt
        self.cy += dcy * dt
        dex = self.hx + drift * self.lapse_dx - (self.ex - self.cx) / tau_e + dcx
        dey = self.hy + drift * self.lapse_dy - (self.ey - self.cy) / tau_e + dcy
        self.ex += dex * dt
        self.ey += dey * dt

        # phases
        self.phase_t += dt
        if self.phase == "insert":
            self.depth = p.insertion_depth_mm * min(1.0, self.phase_t / self.plan.insert_s)
            if self.phase_t >= self.plan.insert_s:
                self.phase, self.phase_t = "adjust", 0.0
        elif self.phase == "adjust":
            if self.phase_t >= self.plan.adjust_s:
                self.phase, self.phase_t = "follow", 0.0
        elif self.phase == "follow":
            self.s = min(2.0, max(0.0, self.s + v_eff / self.plan.vessel_mm * dt))
            if self.s >= 2.0:
                self.phase, self.phase_t = "retract", 0.0
        elif self.phase == "retract":
            self.depth = p.insertion_depth_mm * max(0.0, 1.0 - self.phase_t / self.plan.retract_s)

        # eye rotation follows the target with the user's pace
        tx, ty = self._target()
        if cautious:
            tx, ty = 0.9 * tx, 0.9 * ty
        rate = (u.speed_mm_s / 0.9) / p.eye_tau_s
        dthx, dthy = (tx - self.thx) * rate, (ty - self.thy) * rate
        self.thx += dthx * dt
        self.thy += dthy * dt

        # forces
        tr = u.tremor_mm * math.sin(2 * math.pi * self.plan.tremor_hz * k * dt + self._tremor_phase[0])
        tr2 = u.tremor_mm * math.sin(2 * math.pi * self.plan.tremor_hz * k * dt + self._tremor_phase[1])
        fx = p.eye_stiffness_mN_per_deg * self.thx + p.eye_damping_mNs_per_deg * dthx
        fy = p.eye_stiffness_mN_per_deg * self.thy + p.eye_damping_mNs_per_deg * dthy
        fx += p.port_stiffness_mN_per_mm * (self.ex + tr) + p.port_damping_mNs_per_mm * dex
        fy += p.port_stiffness_mN_per_mm * (self.ey + tr2) + p.port_damping_mNs_per_mm * dey
        contact = min(1.0, self.depth / 2.0)  # no scleral force before the shaft is in the port
        fx, fy = fx * contact, fy * contact

        # FBG tool: Eq. 6 + temperature common mode + noise, then Eq. 5-7
        d_one = p.port_to_segment_one_min_mm + (p.insertion_depth_mm - self.depth)
        shifts = forward_shifts(np.array([[fx, fy]]), np.array([[d_one, d_one + self.cal.delta_l_mm]]), self.cal)[0]
        shifts = shifts + self._temp[k] * p.thermal_pm_per_degc * self._mismatch + self._fbg_noise[k]
        meas = self._w_meas @ shifts.reshape(6)
        self._last_fmag = math.hypot(meas[0], meas[1])
        self._rows.append((k * dt, fx, fy, self.depth, shifts,
                           (lapse_now, drift * self.lapse_dx, drift * self.lapse_dy, self.ex, self.ey, self.cx, self.cy)))
        self.k += 1
        if (self.phase == "retract" and self.phase_t >= self.plan.retract_s) or self.k >= self.n_max:
            self.done = True
        return meas

    @property
    def alarms_judged_false(self) -> int:
        """Alarms the user has judged false so far (``AlarmJudge``)."""
        return sum(not g for _, g in self.judge.judged)

    def compliance(self, now_s: float) -> float:
        """Probability of heeding an alarm starting at ``now_s`` (``AlarmResponse``)."""
        r = self.response
        if math.isinf(r.trust_prior):
            return 1.0
        recent = [g for t, g in self.judge.judged if now_s - t <= r.memory_s]
        genuine = sum(recent)
        return (r.trust_prior + genuine) / (r.trust_prior + len(recent))

    def _respond(self, heard: bool, seen_mN: float, now_s: float) -> bool:
        """Update the alarm bookkeeping with the warning heard now; True while a heeded alarm sounds."""
        onset = heard and not self._heard_prev and now_s - self._heard_last_s > self.response.rearm_s
        self._heard_prev = heard
        if heard:
            self._heard_last_s = now_s
        self.judge.step(onset, heard, seen_mN, now_s)  # an onset first closes the previous alarm's judgement
        if onset:  # then the user decides whether to heed the new alarm
            self.alarms_heard += 1
            u = self._alarm_rng.random()
            self._heeding = bool(u < self.compliance(now_s))
            self.alarms_heeded += int(self._heeding)
        return heard and self._heeding

    def _creep_velocity(self, recentring: bool) -> tuple[float, float]:
        """d(creep)/dt (mm/s): outwards at creep_mm_s_per_deg per degree of eye rotation beyond
        creep_free_deg, leaking with creep_tau_s, re-centred in 0.2 s while cautious or correcting."""
        b = self.behaviour
        if b.creep_mm_s_per_deg == 0.0 and self.cx == 0.0 and self.cy == 0.0:
            return 0.0, 0.0
        if recentring:
            return -self.cx / 0.2, -self.cy / 0.2
        rot = math.hypot(self.thx, self.thy)
        push = b.creep_mm_s_per_deg * max(0.0, rot - b.creep_free_deg)
        ux, uy = (self.thx / rot, self.thy / rot) if rot > 1e-9 else (0.0, 0.0)
        return push * ux - self.cx / b.creep_tau_s, push * uy - self.cy / b.creep_tau_s

    def _target(self) -> tuple[float, float]:
        pl = self.plan
        if self.phase in ("insert",):
            return 0.0, 0.0
        if self.phase == "adjust":
            return pl.view_deg
        if self.phase == "retract":
            return 0.0, 0.0
        r = self.s if self.s <= 1.0 else 2.0 - self.s
        r = math.sin(0.5 * math.pi * r) ** 2
        w = pl.wiggle * math.sin(3 * math.pi * r + pl.wiggle_phase) * r
        ux, uy = pl.vessel_dir
        return (
            pl.view_deg[0] + pl.peak_deg * (r * ux - w * uy),
            pl.view_deg[1] + pl.peak_deg * (r * uy + w * ux),
        )

    def record(self) -> dict[str, np.ndarray]:
        """Arrays of the trial so far: time (T,) s, force (T, 2) mN (Eq. 5-7 of fbg), fbg (T, 2, 3) pm,
        force_true (T, 2) mN, depth (T,) mm, and the hidden state the user's behaviour drives,
        sim_state (T, 7): lapse time left (s, 0 outside a lapse), lapse drift velocity x, y (mm/s),
        pivot misalignment x, y (mm) and its slow creep part x, y (mm, ``Behaviour``) after the sample
        (privileged: only an oracle may read it)."""
        t = np.array([r[0] for r in self._rows])
        ftrue = np.array([[r[1], r[2]] for r in self._rows])
        depth = np.array([r[3] for r in self._rows])
        fbg = np.stack([r[4] for r in self._rows])
        state = np.array([r[5] for r in self._rows])
        return {
            "time": t,
            "force": force_from_shifts(fbg, self.cal).astype(np.float32),
            "fbg": fbg.astype(np.float32),
            "force_true": ftrue.astype(np.float32),
            "depth": depth.astype(np.float32),
            "sim_state": state.astype(np.float32),
        }


def _measurement_matrix(cal: FBGCalibration) -> np.ndarray:
    """The linear map of Eq. 5-7 from the 6 stacked shifts (segment I then II) to (Fx, Fy)."""
    basis = np.eye(6).reshape(6, 2, 3)
    return force_from_shifts(basis, cal).T  # (2, 6)


def run_trial(user: UserProfile, seed: int, warning_fn=None, **kwargs) -> dict[str, np.ndarray]:
    """Run a trial to the end. ``warning_fn(measured_force (2,)) -> bool`` closes the loop
    (its output after sample k sounds during sample k + 1); None is condition C0."""
    trial = VesselFollowingTrial(user, seed, **kwargs)
    warning = False
    while not trial.done:
        meas = trial.step(warning)
        warning = bool(warning_fn(meas)) if warning_fn is not None else False
    return trial.record()
