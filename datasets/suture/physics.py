"""The physics of one suture pull: a silk thread from the stitch through the guide tube to the
forceps, pulled by a teleoperated robot until the load cell reads the target tension.

Causal chain (nothing is painted from the label):

- the thread has slack ``slack_mm`` that the tool takes up first (no tension);
- beyond it the tension follows the series stiffness of the thread (``E_t A / L``, stiffening with
  strain) and of the skin at the stitch (``geometry * E * h``, N/mm, from the skin's elastic
  modulus); at the end of a stitch (condition 2) the apposed wound edges carry most of the pull
  (``EDGE_CONTACT`` x stiffer) and the knot slides, releasing up to ``knot_slip_mm`` of extra slack
  as the tension rises (its friction ``knot_friction_n``);
- the operator drives the tool with the load-cell reading on a display: a proportional controller
  on the error to a ramp that reaches the target in 5-10 s, with an imperfect guess of the
  stiffness and hand tremor;
- the skin's own displacement at the stitch is ``tension / skin stiffness`` (mm): larger for the
  softer skin and for condition 1; the renderer spreads it over the patch (``deformation``).

Slack, knot, thread length, stitch position and pull direction are drawn per sequence, so the
tension is not a function of the tool position alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

THREAD_MODULUS_N_MM2 = 8000.0     # silk, about 8 GPa
THREAD_DIAMETER_MM = 0.10         # USP 5-0
STRAIN_STIFFENING_MM = 4.0        # x_s: tension = k x (1 + x / x_s) beyond the slack
SKIN_THICKNESS_MM = 2.0
SKIN_GEOMETRY = 3.0               # in-plane stiffness at the stitch = SKIN_GEOMETRY * E * h
EDGE_CONTACT = 3.5                # condition 2: apposed wound edges stiffen the skin against the pull
DECAY_MM = 7.0                    # length scale of the skin's displacement field around the stitch
LOAD_CELL_NOISE_N = 0.01          # SD of the load cell's noise
PHYSICS_HZ = 240.0                # internal step of the pull simulation


@dataclass(frozen=True)
class PullParams:
    """What differs between sequences (mm, N, s, rad)."""

    modulus_kpa: float
    condition: int
    target_n: float
    duration_s: float
    slack_mm: float
    thread_length_mm: float
    knot_slip_mm: float
    knot_friction_n: float
    elevation_rad: float           # pull direction above the skin plane
    azimuth_rad: float             # pull direction in the skin plane (0: along -x, away from the rail)
    stitch_mm: tuple[float, float]  # stitch position on the patch (x, y)
    stiffness_guess: float         # the operator's guess of the stiffness / the true one
    gain: float                    # the operator's proportional gain, 1/s

    @property
    def skin_stiffness(self) -> float:
        """N/mm of the skin at the stitch against an in-plane pull."""
        k = SKIN_GEOMETRY * self.modulus_kpa * 1e-3 * SKIN_THICKNESS_MM
        return k * (EDGE_CONTACT if self.condition == 2 else 1.0)

    @property
    def thread_stiffness(self) -> float:
        """N/mm of the free thread (E A / L)."""
        return THREAD_MODULUS_N_MM2 * np.pi * (THREAD_DIAMETER_MM / 2) ** 2 / self.thread_length_mm

    @property
    def stiffness(self) -> float:
        """N/mm of thread and skin in series (small strain)."""
        return 1.0 / (1.0 / self.skin_stiffness + 1.0 / self.thread_stiffness)

    @property
    def pull_direction(self) -> np.ndarray:
        """(3,) unit vector from the stitch towards the tool."""
        e, a = self.elevation_rad, self.azimuth_rad
        return np.array([-np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def draw_pull(modulus_kpa: float, condition: int, target_n: float, rng: np.random.Generator) -> PullParams:
    """One sequence's parameters (documented ranges)."""
    return PullParams(
        modulus_kpa=float(modulus_kpa), condition=int(condition), target_n=float(target_n),
        duration_s=float(rng.uniform(5.0, 10.0)), slack_mm=float(rng.uniform(2.0, 6.0)),
        thread_length_mm=float(rng.uniform(40.0, 60.0)),
        knot_slip_mm=float(rng.uniform(0.5, 1.5)) if condition == 2 else 0.0,
        knot_friction_n=float(rng.uniform(0.3, 1.2)),
        elevation_rad=float(np.radians(rng.uniform(20.0, 40.0))), azimuth_rad=float(np.radians(rng.uniform(-15.0, 15.0))),
        stitch_mm=(float(rng.uniform(-3.0, 3.0)), float(rng.uniform(-3.0, 3.0))),
        stiffness_guess=float(rng.uniform(0.7, 1.3)), gain=float(rng.uniform(2.0, 4.0)),
    )


def tension_at(p: PullParams, d_mm: np.ndarray | float, t_prev: np.ndarray | float = 0.0, iterations: int = 4) -> np.ndarray:
    """Tension (N) for the tool's travel ``d_mm`` along the pull from where the thread is just
    straight-but-slack: the slack (plus the knot slip released by the tension) is taken up first,
    then ``k x (1 + x / x_s)``. Fixed-point iterations on the knot's tension-dependent slip."""
    d = np.asarray(d_mm, dtype=float)
    t = np.asarray(t_prev, dtype=float) + 0 * d
    for _ in range(iterations):
        slack = p.slack_mm + p.knot_slip_mm * (1.0 - np.exp(-t / p.knot_friction_n))
        x = np.maximum(d - slack, 0.0)
        t = p.stiffness * x * (1.0 + x / STRAIN_STIFFENING_MM)
    return t


def min_jerk(tau: np.ndarray) -> np.ndarray:
    """0 -> 1 over tau in [0, 1] with zero velocity and acceleration at both ends."""
    s = np.clip(tau, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


@dataclass(frozen=True)
class Pull:
    """A simulated pull at ``PHYSICS_HZ``: time (s), tool travel (mm), tension (N), the skin's
    displacement at the stitch (mm) and the remaining slack of the thread (mm, for its sag)."""

    t: np.ndarray
    travel_mm: np.ndarray
    tension_n: np.ndarray
    skin_mm: np.ndarray
    slack_left_mm: np.ndarray


def simulate_pull(p: PullParams, rng: np.random.Generator) -> Pull:
    """The operator's closed loop: the desired tension ramps (minimum jerk) from 0.5 s to the
    target at 80 % of the sequence and holds; the tool speed is ``gain * error / guessed stiffness``
    plus the ramp's feed-forward, at least an approach speed while the thread is slack, with
    low-pass hand tremor."""
    dt = 1.0 / PHYSICS_HZ
    n = int(round(p.duration_s * PHYSICS_HZ))
    t = np.arange(n) * dt
    t0, t1 = 0.5, 0.8 * p.duration_s
    desired = p.target_n * min_jerk((t - t0) / (t1 - t0))
    k_guess = p.stiffness * p.stiffness_guess
    tremor = np.convolve(rng.normal(0.0, 0.6, n + 24), np.ones(24) / 24, mode="valid")[:n]  # mm/s, ~10 Hz low-pass
    travel = np.zeros(n)
    tension = np.zeros(n)
    d, f = 0.0, 0.0
    for i in range(n):
        f = float(tension_at(p, d, f))
        tension[i], travel[i] = f, d
        rate = (desired[min(i + 1, n - 1)] - desired[i]) / dt
        v = p.gain * (desired[i] - f) / k_guess + rate / k_guess
        if f < 0.02 and desired[i] > f:
            v = max(v, 3.0)  # taking up the slack at a steady approach speed
        d = max(0.0, d + (v + tremor[i]) * dt)
    slack = p.slack_mm + p.knot_slip_mm * (1.0 - np.exp(-tension / p.knot_friction_n))
    return Pull(t, travel, tension, tension / p.skin_stiffness, np.maximum(slack - travel, 0.0))


def tool_positions(p: PullParams, travel_mm: np.ndarray, anchor_mm: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(T, 3) tool tip in the robot frame (mm): the stitch's position in the robot frame
    (``anchor_mm`` + the stitch on the patch) + (thread length + travel) along the pull, with
    lateral hand tremor."""
    n = len(travel_mm)
    stitch = anchor_mm + np.array([p.stitch_mm[0], p.stitch_mm[1], 0.0])
    lateral = np.cumsum(rng.normal(0.0, 0.004, (n, 3)), axis=0)
    lateral -= np.linspace(0, 1, n)[:, None] * lateral[-1]  # a bounded wander
    return stitch + (p.thread_length_mm * 0.3 + travel_mm)[:, None] * p.pull_direction + lateral


def load_cell(tension_n: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The load cell's reading (N): the tension plus white noise and a small offset."""
    return tension_n + rng.normal(0.0, LOAD_CELL_NOISE_N, len(tension_n)) + rng.normal(0.0, 0.005)


def deformation(p: PullParams, skin_mm: float, points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The skin's displacement field at ``points_xy`` (..., 2) mm on the patch for the stitch
    displacement ``skin_mm``: in-plane (..., 2) towards the pull, decaying as exp(-r / DECAY_MM),
    and the lift (...,) towards the thread, exp(-(r / DECAY_MM)^2), with its gradient (..., 2)."""
    pull = p.pull_direction
    inplane = pull[:2] / max(np.linalg.norm(pull[:2]), 1e-9)
    rel = points_xy - np.asarray(p.stitch_mm)
    r = np.sqrt((rel**2).sum(-1))
    u = (skin_mm * np.exp(-r / DECAY_MM))[..., None] * inplane
    lift_amp = skin_mm * np.tan(p.elevation_rad)
    w = lift_amp * np.exp(-(r / DECAY_MM) ** 2)
    grad = (-2.0 / DECAY_MM**2) * w[..., None] * rel
    return u, w, grad
