"""Teleoperated perforation bench, simulated sample by sample at 1 kHz.

Causal chain (no label is painted into the input): an operator moves the master; the slave's axial
servo follows (optionally gated by the online safety controller); the film responds with its
non-linear impedance and tears at its critical deflection; the strain gauges measure the tip force
with noise; the operator perceives the force through the master (when feedback is on) and the
scene through the endoscope image (delayed), and reacts after a reaction time.

Two operators share this loop:

- ``DemonstrationOperator``: the paper's demonstrations. Several light exploratory pushes, each
  stopped on a felt-force target or a seen depth drawn independently of the film (so it does not
  carry the film's force at the tear; on soft films one can cross level 1, measured and
  reported), then a push that perforates; after feeling the drop the operator withdraws. An
  event-free demonstration ends with a firm press instead, which stops before the tear.
- ``ExplorationSubject``: the paper's section III-D. A subject compares two films by pressing them
  alternately, escalating the press force because the films feel alike, up to the subject's own
  ceiling (``SubjectPopulation``: drawn so that not every subject reaches f_p); the subject stops a
  press when the felt force reaches the intended force, when the delayed image shows the intended
  deformation, or when the image shows that the instrument stopped moving.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from datasets.perforation.physics import FilmParams, ForceSensor, MembraneFilm, SensorParams, SlaveAxis, SlaveParams


@dataclass
class Perception:
    """What the operator perceives at one sample."""

    t: float
    felt_N: float          # force displayed by the master (0 when feedback is off)
    seen_depth_mm: float   # depth in the (delayed) endoscope image
    seen_moving: bool      # the image shows the instrument advancing
    perforation_felt: bool # a sudden force drop was felt or the tear was seen


class Operator(Protocol):
    done: bool

    def command(self, perception: Perception, dt: float) -> float:
        """Master position (mm along the axis) for this sample."""


class Gate(Protocol):
    def gate(self, master_mm: float) -> float:
        """Slave position target for the master's position."""

    def update(self, force_N: float, depth_mm: float) -> int: ...

    @property
    def feedback_on(self) -> bool: ...


def min_jerk(s: float) -> float:
    """Minimum-jerk position profile on s in [0, 1]."""
    s = min(1.0, max(0.0, s))
    return s**3 * (10 - 15 * s + 6 * s * s)


@dataclass(frozen=True)
class Segment:
    t0: float
    x0: float
    x1: float
    duration: float

    def position(self, t: float) -> float:
        return self.x0 + (self.x1 - self.x0) * min_jerk((t - self.t0) / self.duration)


@dataclass
class Tremor:
    """Physiological tremor (8-12 Hz) of the operator's hand on the master, mm."""

    amplitude_mm: float
    freq_hz: float
    phase: float

    def at(self, t: float) -> float:
        return self.amplitude_mm * math.sin(2 * math.pi * self.freq_hz * t + self.phase)


@dataclass(frozen=True)
class ExploratoryStyle:
    """How a demonstrator presses lightly, drawn independently of the film (forces in N, depths in mm,
    speeds in mm/s). Each exploratory press advances on a minimum-jerk plan to a depth it means to
    see in the endoscope image (``depth_cap_mm``) and stops earlier, a reaction time after the felt
    force reaches its target (``felt_target_N``, log-uniform): the stop uses only what the operator
    perceives (the force and the image), never the film's force or deflection at the tear. (Before
    the issue-10 review each push stopped at 5-15 % of its own film's f_p, which carries the tear
    deflection: the operator's behaviour leaked the label's hidden quantity.)

    Consequence: on a soft film (f_p near 1.4-1.8 N, level 1 from 0.3-0.36 N) a press can reach
    level 1; on a stiff one it stays far below it. Measured on the default population with 4
    pushes (seed 0, ``tests/datasets/perforation/test_perforation_simulation.py``): the largest exploratory force is a
    median 0.11 f_p (max 0.27); 2 of the first 40 demonstrations (5 %) have an exploratory push at
    level 1, 1 of the 12 of the default store (D005, f_p 1.4 N, 0.27 f_p); none reaches level 2.
    The felt force is the master's force low-passed over 30 ms (the gauges' noise does not stop a
    press before contact)."""

    felt_target_N: tuple[float, float] = (0.12, 0.35)
    depth_cap_mm: tuple[float, float] = (1.5, 2.5)
    speed_mm_s: tuple[float, float] = (2.0, 5.0)
    firm_target_N: tuple[float, float] = (0.5, 1.0)   # the last press of an event-free demonstration
    firm_depth_cap_mm: tuple[float, float] = (3.0, 3.8)
    perforating_depth_mm: float = 10.0               # planned depth of the perforating push (beyond every tear)


class DemonstrationOperator:
    """Light exploratory pushes, then (``perforate``) a perforating push; withdraws ``reaction_s``
    after feeling the tear.

    Exploratory pushes stop on a felt-force target or a seen depth drawn from ``ExploratoryStyle``
    independently of the film (the operator cannot know the force or deflection at which this film
    will tear); so whether an exploratory push crosses level 1 (0.2 f_p) depends on the film:
    rarely on the default population (5 % of demonstrations, numbers in ``ExploratoryStyle``; the
    store's ``exploratory_peak_over_f_p`` records it per demonstration), not excluded by construction.
    The perforating push is planned to a fixed depth
    (``perforating_depth_mm``), not to this film's tear deflection.

    With ``perforate=False`` (an event-free demonstration) the last press is a firm one (a larger
    felt-force target, a deeper seen depth) that stops before the tear on the default films (it
    peaks at 0.17-0.42 of its film's tear force over the first 12 seeds, 0.23-0.34 in the default
    store: often level 1 of that film, rarely level 2); the caller records the outcome
    (``run_session``) rather than the operator knowing x_p."""

    def __init__(self, rng: np.random.Generator, n_pushes: int, film: FilmParams | None = None, gap_mm: float = 2.0,
                 style: ExploratoryStyle | None = None, perforate: bool = True) -> None:
        del film  # the operator does not see the film's parameters; kept for callers' signature
        st = style or ExploratoryStyle()
        self.rng, self.gap, self.style = rng, gap_mm, st
        self.reaction_s = float(rng.uniform(0.18, 0.3))
        self.tremor = Tremor(float(rng.uniform(0.005, 0.02)), float(rng.uniform(8, 12)), float(rng.uniform(0, 2 * np.pi)))
        n_light = max(0, n_pushes - 1)  # an event-free demonstration: n_pushes - 1 light presses and a firm one
        self.presses: list[tuple[float, float, float]] = []  # (felt target N, depth cap mm, speed mm/s)
        targets = sorted(float(np.exp(rng.uniform(*np.log(st.felt_target_N)))) for _ in range(n_light))
        for f in targets:
            self.presses.append((f, float(rng.uniform(*st.depth_cap_mm)), float(rng.uniform(*st.speed_mm_s))))
        if not perforate:
            self.presses.append((float(rng.uniform(*st.firm_target_N)), float(rng.uniform(*st.firm_depth_cap_mm)), float(rng.uniform(*st.speed_mm_s))))
        self.perforate = perforate
        self.perforating_speed = float(rng.uniform(4.0, 11.0))
        self._pauses = [(float(rng.uniform(0.1, 0.4)), float(rng.uniform(0.3, 0.6)), float(rng.uniform(0.2, 0.6))) for _ in self.presses]
        self.press = 0
        self.segment = Segment(float(rng.uniform(0.2, 0.5)), -gap_mm, -gap_mm, 1e-3)
        self.phase = "idle"
        self.stop_at = math.inf
        self.withdraw: Segment | None = None
        self.done = False
        self._end_t = math.inf
        self.press_log: list[dict] = []
        self.felt_tau_s = 0.03  # s: the force the hand feels, low-passed (the master's display and the hand's bandwidth)
        self._felt = 0.0

    def _start_next(self, t: float) -> None:
        if self.press < len(self.presses):
            _, cap, speed = self.presses[self.press]
            self.segment = Segment(t, -self.gap, cap, (cap + self.gap) / speed)
            self.phase, self.stop_at = "press", math.inf
        elif self.perforate:
            target = self.style.perforating_depth_mm
            self.segment = Segment(t, -self.gap, target, (target + self.gap) / self.perforating_speed)
            self.phase = "perforate"
        else:
            self.phase, self._end_t = "end", t + 0.3

    def planned(self, t: float) -> float:
        if self.withdraw is not None:
            return self.withdraw.position(t)
        return self.segment.position(t)

    def command(self, p: Perception, dt: float) -> float:
        t = p.t
        if p.perforation_felt and self.withdraw is None:
            start = t + self.reaction_s
            self.withdraw = Segment(start, self.planned(start), -self.gap, 0.5)
            self._end_t = start + 0.8
        elif self.withdraw is None:
            self._step(p, dt)
        if t >= self._end_t:
            self.done = True
        return self.planned(t) + self.tremor.at(t)

    def _step(self, p: Perception, dt: float) -> None:
        t, seg = p.t, self.segment
        # the hand feels the master's force low-passed (time constant ``felt_tau_s``), not the gauges' 1 kHz noise
        if self.phase == "press":
            self._felt += (p.felt_N - self._felt) * min(1.0, dt / self.felt_tau_s)
        else:
            self._felt = 0.0
        if self.phase == "idle" and t >= seg.t0 + seg.duration:
            self._start_next(t)
        elif self.phase == "press":
            target, cap, _ = self.presses[self.press]
            if self.stop_at == math.inf and self._felt >= target:
                self.stop_at = t + self.reaction_s  # the felt force reached the target: stop after a reaction time
            reached = t >= seg.t0 + seg.duration
            if t >= self.stop_at or reached:
                hold, back, pause = self._pauses[self.press]
                x = seg.position(t)
                stop = "image" if reached and t < self.stop_at else "force"
                self.press_log.append({"press": self.press, "target_N": target, "depth_cap_mm": cap, "stop": stop, "t": t})
                self.segment = Segment(t + hold, x, -self.gap, back)  # holds at x until t + hold (min_jerk clamps)
                self.phase = "back"
                self._back_end = t + hold + back + pause
        elif self.phase == "back" and t >= self._back_end:
            self.press += 1
            self._start_next(t)

    @property
    def exploratory_end_t(self) -> float:
        """Start time (s) of the perforating push (inf before it starts)."""
        return self.segment.t0 if self.phase == "perforate" else math.inf


@dataclass(frozen=True)
class SubjectProfile:
    """One exploration-study subject. Forces in N, speeds in mm/s, times in s."""

    name: str
    speed_mm_s: float
    reaction_s: float
    first_press_N: float
    escalation: float        # relative increase of the intended force per press (the films feel alike)
    max_press_N: float       # the subject never means to press harder than this
    visual_depth_mm: float   # deformation the subject wants to see (a stop cue in the delayed image)
    hold_s: float = 0.3
    tremor_mm: float = 0.012


@dataclass(frozen=True)
class SubjectPopulation:
    """How exploration subjects differ (the paper: five engineering students, no numbers given).

    The intended force ceiling is log-normal around ``max_press_median_N`` (default 1.5 N, log SD
    0.35: a 90 % range of about 0.8-2.7 N, i.e. about 0.25-0.8 of the median film's f_p of 3.4 N).
    A subject keeps advancing for a reaction time after the felt force reaches the intended one
    (speed x reaction: 1-2.5 mm of extra deflection on the stiffening film), so a press aimed at
    about 0.3 f_p or more can tear it: with this ceiling about two thirds of drawn subjects perforate
    with conventional feedback (20 of 30 subjects of another seed; the paper: 4 of 5), the rest stay
    below their film's f_p. The old fixed profiles escalated to 5-8 N, above every film's f_p, and so
    perforated by construction. The wanted visual deformation is uniform in ``visual_depth_mm``
    (3.5-7 mm around the median tear deflection of 6 mm). Speeds, reactions and the first press
    follow the old profiles' ranges.
    """

    speed_mm_s: tuple[float, float] = (5.0, 9.0)
    reaction_s: tuple[float, float] = (0.20, 0.28)
    first_press_N: tuple[float, float] = (0.8, 1.5)
    escalation: tuple[float, float] = (0.06, 0.15)
    max_press_median_N: float = 1.5
    max_press_log_sd: float = 0.35
    visual_depth_mm: tuple[float, float] = (3.5, 7.0)

    def draw(self, name: str, rng: np.random.Generator) -> SubjectProfile:
        """One subject; the draws come from ``rng`` in a fixed order."""
        speed = float(rng.uniform(*self.speed_mm_s))
        reaction = float(rng.uniform(*self.reaction_s))
        first = float(rng.uniform(*self.first_press_N))
        escalation = float(rng.uniform(*self.escalation))
        ceiling = float(self.max_press_median_N * np.exp(rng.normal(0.0, self.max_press_log_sd)))
        visual = float(rng.uniform(*self.visual_depth_mm))
        return SubjectProfile(name, speed, reaction, min(first, ceiling), escalation, ceiling, visual)


class ExplorationSubject:
    """Presses two films alternately (``n_presses`` in all), stopping each press on the first cue."""

    def __init__(self, profile: SubjectProfile, rng: np.random.Generator, n_presses: int, gap_mm: float = 2.0, image_delay_s: float = 0.2) -> None:
        self.p = profile
        self.rng = rng
        self.n_presses = n_presses
        self.gap = gap_mm
        self.image_delay = image_delay_s
        self.tremor = Tremor(profile.tremor_mm, float(rng.uniform(8, 12)), float(rng.uniform(0, 2 * np.pi)))
        self.press = 0
        self.state = "pause"
        self.t_state = 0.0
        self.stop_at = math.inf
        self.stop_reason = ""
        self.x = -gap_mm
        self.done = False
        self.perforated_press: int | None = None
        self.press_log: list[dict] = []
        self._intended = profile.first_press_N
        self._still_since: float | None = None
        self._peak_felt = 0.0

    @property
    def film(self) -> str:
        return "A" if self.press % 2 == 0 else "B"

    def _begin_press(self, t: float) -> None:
        jitter = float(self.rng.normal(1.0, 0.08))
        self._target = min(self.p.max_press_N, self._intended * jitter)
        self._speed = self.p.speed_mm_s * float(self.rng.uniform(0.8, 1.2))
        self.state, self.t_state, self.stop_at, self._still_since, self._peak_felt = "advance", t, math.inf, None, 0.0

    def command(self, s: Perception, dt: float) -> float:
        t = s.t
        if s.perforation_felt and self.perforated_press is None:
            self.perforated_press = self.press
            self.stop_reason = "perforation"
            self.state, self.t_state = "withdraw", t + self.p.reaction_s
            self._log(t, "perforation")
        if self.state == "pause":
            if t - self.t_state >= 0.5:
                if self.press >= self.n_presses or self.perforated_press is not None:
                    self.done = True
                    return 0.0
                self._begin_press(t)
        elif self.state == "advance":
            self._peak_felt = max(self._peak_felt, s.felt_N)
            if self.stop_at == math.inf:
                reason = ""
                if s.felt_N >= self._target:
                    reason = "force"
                elif s.seen_depth_mm >= self.p.visual_depth_mm:
                    reason = "image"
                elif not s.seen_moving and t - self.t_state > self.image_delay + 0.3:
                    self._still_since = self._still_since if self._still_since is not None else t
                    if t - self._still_since > 0.1:
                        reason = "stopped"
                else:
                    self._still_since = None
                if reason:
                    self.stop_at, self.stop_reason = t + self.p.reaction_s, reason
            if t >= self.stop_at:
                self.state, self.t_state = "hold", t
            else:
                self.x += self._speed * dt
        elif self.state == "hold":
            if t - self.t_state >= self.p.hold_s:
                self._log(t, self.stop_reason)
                self.state, self.t_state = "withdraw", t
        elif self.state == "withdraw":
            if t >= self.t_state:
                self.x -= 2.0 * self.p.speed_mm_s * dt
                if self.x <= -self.gap:
                    self.x = -self.gap
                    self.press += 1
                    self._intended *= 1.0 + self.p.escalation
                    self.state, self.t_state = "pause", t
        return self.x + self.tremor.at(t)

    def _log(self, t: float, reason: str) -> None:
        self.press_log.append({"press": self.press, "film": self.film, "intended_N": self._target, "stop": reason, "t": t})


@dataclass(frozen=True)
class BenchParams:
    """Sampling and perception parameters of a session."""

    sample_rate_hz: float = 1000.0
    image_delay_s: float = 0.2
    feedback_gain: float = 1.0
    drop_perception_N: float = 0.8   # a force drop this large within 20 ms is felt as a tear
    max_duration_s: float = 120.0
    slave: SlaveParams = field(default_factory=SlaveParams)
    sensor: SensorParams = field(default_factory=SensorParams)


@dataclass
class SessionResult:
    """Channels of one session (arrays of length T) and what happened."""

    arrays: dict[str, np.ndarray]
    f_perforation: float | None
    perforation_index: int | None
    levels: np.ndarray | None = None


def run_session(
    operator, film_params: FilmParams, rng: np.random.Generator, bench: BenchParams | None = None,
    controller: Gate | None = None,
) -> SessionResult:
    """Simulate until the operator is done. ``controller`` (the online safety controller) sees each
    measured sample and turns the master's position into the slave's target (holding the slave when
    motion is off); without it the slave follows the master and feedback is always on."""
    bench = bench or BenchParams()
    dt = 1.0 / bench.sample_rate_hz
    film = MembraneFilm(film_params)
    slave = SlaveAxis(bench.slave, -2.0, dt)
    sensor = ForceSensor(bench.sensor, rng)
    delay_n = max(1, int(round(bench.image_delay_s / dt)))
    image = deque([slave.x] * (delay_n + 50), maxlen=delay_n + 50)
    recent = deque([0.0] * 20, maxlen=20)
    rows_t, rows_f, rows_x, rows_v, rows_ft, rows_level = [], [], [], [], [], []
    perceived_tear = False
    felt = 0.0
    n = 0
    perforation_index = None
    while not operator.done and n * dt < bench.max_duration_s:
        t = n * dt
        seen = image[-delay_n]
        seen_before = image[-delay_n - 40]
        perception = Perception(t, felt, seen, seen - seen_before > 0.02, perceived_tear)
        master = operator.command(perception, dt)
        slave_target = controller.gate(master) if controller is not None else master
        x, v = slave.step(slave_target)
        was_perforated = film.perforated
        f_true = film.force(t, x, v)
        z = sensor.measure(f_true)
        depth = slave.measured_depth()
        if film.perforated and not was_perforated:
            perforation_index = n + 1
        feedback = True
        if controller is not None:
            rows_level.append(controller.update(z, depth))
            feedback = controller.feedback_on
        felt = bench.feedback_gain * z if feedback else 0.0
        recent.append(z)
        if film.perforated and (max(recent) - z > bench.drop_perception_N or image[-delay_n] > film_params.x_perforation_mm):
            perceived_tear = True
        image.append(x)
        rows_t.append(t)
        rows_f.append(z)
        rows_x.append(depth)
        rows_v.append(v)
        rows_ft.append(f_true)
        n += 1
    arrays = {
        "time": np.asarray(rows_t, dtype=np.float64),
        "force": np.asarray(rows_f, dtype=np.float32),
        "depth": np.asarray(rows_x, dtype=np.float64),
        "velocity": np.asarray(rows_v, dtype=np.float32),
        "force_true": np.asarray(rows_ft, dtype=np.float32),
    }
    levels = np.asarray(rows_level, dtype=np.int64) if controller is not None else None
    return SessionResult(arrays, film.f_perforation, perforation_index, levels)
