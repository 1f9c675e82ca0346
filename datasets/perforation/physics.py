"""Physics of the perforation bench: a clamped thin film, the slave's axial servo and the strain-gauge
force sensor. Units: mm, s, N.

The film (the paper's 8 um PVC membrane) is indented by the instrument tip. Its contact force is the
membrane law of a clamped film under a point load, a pretension term plus the stretching term that
stiffens with depth, plus a viscous term:

    f = s * (k1 * x + k3 * x**3) + c * s * x_dot          for x > 0 (x: depth beyond the rest plane)

The film tears when its deflection reaches a critical value x_p (a critical strain), so the force
at perforation f_p = f(x_p) varies between films with the stiffness scale ``s`` (material, clamping
pretension and thickness), with x_p, and slightly with the pushing speed (``FilmPopulation``: about
39 % between films, so the force alone does not say how close a film is to tearing). At the tear
the force collapses within a few ms (the sudden drop of the paper's Fig. 7), the instrument rings
briefly, and a small friction force remains while the tip slides through the hole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FilmParams:
    """One film sample. ``stiffness_scale`` multiplies k1, k3 and c (tension / clamping varies)."""

    k1_N_per_mm: float = 0.12
    k3_N_per_mm3: float = 0.0125
    c_Ns_per_mm: float = 0.004
    stiffness_scale: float = 1.0
    x_perforation_mm: float = 6.0
    tear_ms: float = 3.0
    ring_hz: float = 85.0
    ring_decay_ms: float = 12.0
    ring_fraction: float = 0.12
    friction_N: float = 0.15
    thickness_um: float = 8.0   # recorded only; its effect on stiffness is in ``stiffness_scale``

    def depth_at_force(self, f_N: float) -> float:
        """Depth (mm) at which the elastic force reaches ``f_N`` (the inverse of ``static_force``, by bisection)."""
        if f_N <= 0.0:
            return 0.0
        lo, hi = 0.0, 1.0
        while self.static_force(hi) < f_N:
            hi *= 2.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.static_force(mid) < f_N else (lo, mid)
        return 0.5 * (lo + hi)

    def static_force(self, x_mm: float) -> float:
        """Elastic force at depth ``x_mm`` (N); zero out of contact."""
        if x_mm <= 0.0:
            return 0.0
        return self.stiffness_scale * (self.k1_N_per_mm * x_mm + self.k3_N_per_mm3 * x_mm**3)


@dataclass(frozen=True)
class FilmPopulation:
    """How films vary between samples: stiffness (clamping tension, material batch), thickness and
    critical deflection at the tear.

    - ``stiffness_log_sd``: log-normal scale of the membrane stiffness per unit thickness. PVC cling
      film's modulus and the pretension a hand-clamped ring gives differ by tens of percent between
      rolls and mountings; 0.25 (about +-25 %) is the default.
    - ``thickness_um_mean`` / ``thickness_sd_um``: the paper's 8 um film; commercial cling film is
      specified to about +-10-15 %, so 1.0 um SD. Membrane stiffness scales with thickness
      (``stiffness_scale = exp(N(0, log_sd)) * thickness / mean``).
    - ``x_perforation_mean_mm`` / ``x_perforation_sd_mm``: deflection at the tear (a critical strain,
      which varies with defects and the tip's position on the film); 0.6 mm SD (10 %).

    With the defaults f_p varies by about 39 % (CV; 90 % range 1.8-6.2 N, median 3.4 N) between films
    (the old 5 % / 0.15 mm, one uniform material, gave about 8 %): a fixed fraction of the mean f_p then no longer names the risk level,
    which is the question the paper's impedance features are meant to answer. ``stiffness_log_mean``
    shifts a whole batch (a held-out batch of the exploration study)."""

    stiffness_log_sd: float = 0.25
    stiffness_log_mean: float = 0.0
    thickness_um_mean: float = 8.0
    thickness_sd_um: float = 1.0
    x_perforation_mean_mm: float = 6.0
    x_perforation_sd_mm: float = 0.6

    def draw(self, rng: np.random.Generator, base: FilmParams | None = None) -> FilmParams:
        """One film; draws from ``rng`` in a fixed order (stiffness, tear deflection, thickness)."""
        base = base or FilmParams()
        stiffness = float(np.exp(rng.normal(self.stiffness_log_mean, self.stiffness_log_sd)))
        x_p = float(max(3.0, rng.normal(self.x_perforation_mean_mm, self.x_perforation_sd_mm)))
        thickness = float(max(0.5 * self.thickness_um_mean, rng.normal(self.thickness_um_mean, self.thickness_sd_um))) if self.thickness_sd_um > 0 \
            else self.thickness_um_mean
        return FilmParams(
            k1_N_per_mm=base.k1_N_per_mm, k3_N_per_mm3=base.k3_N_per_mm3, c_Ns_per_mm=base.c_Ns_per_mm,
            stiffness_scale=stiffness * thickness / self.thickness_um_mean, x_perforation_mm=x_p,
            tear_ms=base.tear_ms, ring_hz=base.ring_hz, ring_decay_ms=base.ring_decay_ms,
            ring_fraction=base.ring_fraction, friction_N=base.friction_N, thickness_um=thickness,
        )


class MembraneFilm:
    """The film's state over one session: intact until the deflection reaches ``x_perforation_mm``."""

    def __init__(self, params: FilmParams) -> None:
        self.p = params
        self.perforated = False
        self.t_perforation: float | None = None
        self.f_perforation: float | None = None

    def force(self, t: float, x_mm: float, v_mm_s: float) -> float:
        """Contact force (N) at time ``t`` for tip depth ``x_mm`` and velocity ``v_mm_s``."""
        p = self.p
        if not self.perforated:
            if x_mm <= 0.0:
                return 0.0
            f = p.static_force(x_mm) + p.stiffness_scale * p.c_Ns_per_mm * v_mm_s
            f = max(0.0, f)
            if x_mm >= p.x_perforation_mm:
                self.perforated, self.t_perforation, self.f_perforation = True, t, f
            return f
        dt_ms = (t - float(self.t_perforation)) * 1e3
        f_p = float(self.f_perforation)
        drop = f_p * math.exp(-dt_ms / p.tear_ms)
        ring = p.ring_fraction * f_p * math.exp(-dt_ms / p.ring_decay_ms) * math.sin(2 * math.pi * p.ring_hz * dt_ms / 1e3)
        friction = p.friction_N if (x_mm > 0.0 and v_mm_s > 0.0) else 0.0
        return max(0.0, drop + ring + friction)


@dataclass(frozen=True)
class SlaveParams:
    """Axial position servo of the slave (first-order lag) and its encoder."""

    servo_tau_s: float = 0.015
    encoder_resolution_mm: float = 0.001


class SlaveAxis:
    """The instrument's axial position follows the commanded position through a first-order lag."""

    def __init__(self, params: SlaveParams, x0_mm: float, dt_s: float) -> None:
        self.p = params
        self.x = float(x0_mm)
        self.v = 0.0
        self._alpha = 1.0 - math.exp(-dt_s / params.servo_tau_s)
        self._dt = dt_s

    def step(self, x_cmd_mm: float) -> tuple[float, float]:
        """Advance one sample towards ``x_cmd_mm``; returns (position mm, velocity mm/s)."""
        x_new = self.x + self._alpha * (x_cmd_mm - self.x)
        self.v = (x_new - self.x) / self._dt
        self.x = x_new
        return self.x, self.v

    def measured_depth(self) -> float:
        """Encoder reading of the depth (quantised)."""
        r = self.p.encoder_resolution_mm
        return round(self.x / r) * r if r > 0 else self.x


@dataclass(frozen=True)
class SensorParams:
    """Strain-gauge force sensor: 0-15 N range, about 0.2 N accuracy (offset + white noise)."""

    noise_sd_N: float = 0.06
    offset_sd_N: float = 0.05
    range_N: tuple[float, float] = (-0.5, 15.0)


class ForceSensor:
    """Measured force = true force + a per-session offset + white noise, clipped to the range."""

    def __init__(self, params: SensorParams, rng: np.random.Generator) -> None:
        self.p = params
        self.rng = rng
        self.offset = float(rng.normal(0.0, params.offset_sd_N))

    def measure(self, f_true: float) -> float:
        lo, hi = self.p.range_N
        return float(min(hi, max(lo, f_true + self.offset + self.rng.normal(0.0, self.p.noise_sd_N))))
