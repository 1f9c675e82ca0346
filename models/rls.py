"""Recursive least squares with a forgetting factor (e.g. an online contact-impedance estimate), in a form that
stays numerically stable at lambda = 0.9.

    K_n = P_{n-1} u_n / (lambda + u_n^T P_{n-1} u_n)
    W_n = W_{n-1} + K_n (d_n - u_n^T W_{n-1})
    P_n = (P_{n-1} - K_n (P_{n-1} u_n)^T) / lambda

Stability measures (the textbook update loses symmetry and blows up within a few thousand samples
at lambda = 0.9 in double precision):

- P is updated through the outer product of one vector, g g^T / (lambda + u^T g) with g = P u, and
  only its upper triangle is kept, so it is symmetric by construction.
- Regressors are divided by ``scale`` (their typical magnitude) so that P0 = I is a sensible prior
  and the numbers stay near unit size; weights are returned in the original units.
- Without excitation (u = 0, e.g. while the instrument is held still) P grows by 1/lambda per
  sample (covariance wind-up: 1.1^1000 = 2.5e41). Its trace is bounded by ``trace_max`` by
  scaling it down, the standard bounded-covariance variant; RLS is exact whenever the bound does
  not bind.

Excitation gating (``gate`` > 0; 0 is the paper's plain RLS): a sample whose scaled regressor
norm |u / scale| is below ``gate`` leaves the weights and P unchanged, so the estimate holds its
last well-excited value while the instrument is (nearly) still instead of fitting the sensor noise
of a regressor close to zero with a wound-up P. This is conditional updating, the dead zone on
excitation of adaptive control (Astrom and Wittenmark, Adaptive Control, on
"conditional updating"; Ioannou and Sun, Robust Adaptive Control, on dead zones).

``RLSStream`` (one sample at a time, the online detector) and ``rls_batch`` (a whole recording)
are one implementation.
"""

from __future__ import annotations

import numpy as np

from core.errors import ConfigError


class RLSStream:
    """Two-parameter RLS in plain floats: ``update(u1, u2, d) -> (w1, w2)`` in original units."""

    def __init__(self, lam: float = 0.9, p0: float = 1.0, scale: tuple[float, float] = (1.0, 1.0), trace_max: float = 1e4,
                 gate: float = 0.0) -> None:
        if not 0.0 < lam <= 1.0:
            raise ConfigError(f"forgetting factor must be in (0, 1], got {lam}")
        if min(scale) <= 0:
            raise ConfigError(f"regressor scales must be positive, got {scale}")
        if gate < 0:
            raise ConfigError(f"excitation gate must be >= 0, got {gate}")
        self.lam, self.p0, self.trace_max, self.gate2 = float(lam), float(p0), float(trace_max), float(gate) ** 2
        self.s1, self.s2 = float(scale[0]), float(scale[1])
        self.reset()

    def reset(self) -> None:
        self.w1 = self.w2 = 0.0
        self.p11, self.p12, self.p22 = self.p0, 0.0, self.p0

    def update(self, u1: float, u2: float, d: float) -> tuple[float, float]:
        x1, x2 = u1 / self.s1, u2 / self.s2
        if x1 * x1 + x2 * x2 < self.gate2:   # not excited: hold the estimate (and P)
            return self.w1 / self.s1, self.w2 / self.s2
        p11, p12, p22, lam = self.p11, self.p12, self.p22, self.lam
        g1 = p11 * x1 + p12 * x2
        g2 = p12 * x1 + p22 * x2
        den = lam + x1 * g1 + x2 * g2
        err = d - (x1 * self.w1 + x2 * self.w2)
        self.w1 += g1 / den * err
        self.w2 += g2 / den * err
        p11 = (p11 - g1 * g1 / den) / lam
        p12 = (p12 - g1 * g2 / den) / lam
        p22 = (p22 - g2 * g2 / den) / lam
        tr = p11 + p22
        if tr > self.trace_max:
            f = self.trace_max / tr
            p11, p12, p22 = p11 * f, p12 * f, p22 * f
        self.p11, self.p12, self.p22 = p11, p12, p22
        return self.w1 / self.s1, self.w2 / self.s2

    @property
    def P(self) -> np.ndarray:
        """Covariance in the scaled coordinates (2, 2)."""
        return np.array([[self.p11, self.p12], [self.p12, self.p22]])


def rls_batch(u: np.ndarray, d: np.ndarray, lam: float = 0.9, p0: float = 1.0, scale: tuple[float, float] = (1.0, 1.0), trace_max: float = 1e4,
              gate: float = 0.0) -> np.ndarray:
    """Weights after every sample: u (T, 2), d (T,) -> (T, 2) in the units of d / u."""
    stream = RLSStream(lam, p0, scale, trace_max, gate)
    out = np.empty((len(d), 2))
    update = stream.update
    for i, (a, b, t) in enumerate(zip(u[:, 0].tolist(), u[:, 1].tolist(), np.asarray(d, dtype=float).tolist(), strict=True)):
        out[i] = update(a, b, t)
    return out


def regressor_scale(u: np.ndarray, floor: float = 1e-12) -> tuple[float, float]:
    """RMS of each regressor over its non-zero samples (the typical magnitude ``scale`` expects)."""
    out = []
    for j in range(u.shape[1]):
        col = u[:, j]
        nz = col[np.abs(col) > floor]
        out.append(float(np.sqrt(np.mean(nz**2))) if len(nz) else 1.0)
    return out[0], out[1]
