"""Teleoperated perforation bench, simulated sample by sample at 1 kHz.

Causal chain (no label is painted into the input): an operator moves the master; the slave's axial
servo follows (optionally gated by the online safety controller); the film responds with its
non-linear impedance and tears at its critical deflection; the strain gauges measure the tip force
with noise; the operator perceives the force through the master (when feedback is on) and the
scene through the endoscope image (delayed), and reacts after a reaction time.

Two operators share this loop:

- ``DemonstrationOperator``: the paper's demonstrations. Several light exploratory pushes (each
  below 0.2 f_p of its film, so only the perforating push crosses level 1), then a push that
  perforates; after feeling the drop the operator withdraws.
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


class DemonstrationOperator:
    """Light exploratory pushes, then a perforating push; withdraws ``reaction_s`` after the tear.

    Only the perforating push crosses level 1 (0.2 f_p): each exploratory push presses until the
    elastic force reaches ``light_fraction`` (uniform, default 5-15 %) of this film's force at the
    tear, i.e. the operator presses each film lightly *for that film* (on a stiff film a light touch
    is a larger force than on a soft one), as the paper's demonstrations did (its Table I has only
    about 0.45 % of the samples at level 1, which leaves no room for exploratory pushes there). The
    viscous term adds at most about 0.02 f_p at the fastest pushes, so an exploratory push stays
    below 0.2 f_p (tested)."""

    def __init__(self, rng: np.random.Generator, n_pushes: int, film: FilmParams | None = None, gap_mm: float = 2.0,
                 light_fraction: tuple[float, float] = (0.05, 0.15)) -> None:
        film = film or FilmParams()
        self.rng = rng
        self.gap = gap_mm
        self.reaction_s = float(rng.uniform(0.18, 0.3))
        self.tremor = Tremor(float(rng.uniform(0.005, 0.02)), float(rng.uniform(8, 12)), float(rng.uniform(0, 2 * np.pi)))
        self.segments: list[Segment] = []
        t, x = float(rng.uniform(0.2, 0.5)), -gap_mm
        f_tear = film.static_force(film.x_perforation_mm)
        fractions = sorted(rng.uniform(*light_fraction, size=max(0, n_pushes - 1)))
        for u in fractions:
            d = film.depth_at_force(float(u) * f_tear)
            speed = float(rng.uniform(4.0, 11.0))
            dur = (d + gap_mm) / speed
            self.segments.append(Segment(t, x, d, dur))
            t += dur + float(rng.uniform(0.1, 0.4))  # hold
            back = float(rng.uniform(0.3, 0.6))
            self.segments.append(Segment(t, d, -gap_mm, back))
            t += back + float(rng.uniform(0.2, 0.6))
            x = -gap_mm
        speed = float(rng.uniform(4.0, 11.0))
        target = 1.5 * film.x_perforation_mm  # planned well through the film: it tears on the way
        self.segments.append(Segment(t, x, target, (target + gap_mm) / speed))
        self.withdraw: Segment | None = None
        self.done = False
        self._end_t = math.inf

    def planned(self, t: float) -> float:
        if self.withdraw is not None:
            return self.withdraw.position(t)
        seg = self.segments[0]
        for s in self.segments:
            if t >= s.t0:
                seg = s
        return seg.position(t)

    def command(self, p: Perception, dt: float) -> float:
        if p.perforation_felt and self.withdraw is None:
            start = p.t + self.reaction_s
            x_now = self.planned(start)
            self.withdraw = Segment(start, x_now, -self.gap, 0.5)
            self._end_t = start + 0.8
        if p.t >= self._end_t:
            self.done = True
        return self.planned(p.t) + self.tremor.at(p.t)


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
