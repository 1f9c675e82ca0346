"""Signal-processing front end of the perforation detector: tip force and pushing depth (1 kHz) ->
features [f_hat, df_hat, v, a, k_hat, c_hat] (the paper's Sec. II-B to II-D) and x_c, the contact
depth beyond the film's rest plane (ours, not the paper's: offered to the classifiers as a feature).

1. Kinematics: v and a of the instrument from the depth by differencing, each through a one-pole
   low-pass (``velocity_cutoff_hz``), causal so the online detector computes the same values.
2. Kalman smoother, Eq. 1-2: state [f, f_dot] (f_dot per sample), A = [[1, 1], [0, 1]],
   B = [[k, c, 0], [0, k, c]] on u = [dx, dx_dot, dx_ddot] (per-sample differences), H = [1, 0],
   Q, R from config, k and c the prior impedance estimates (k_bar, c_bar). Offline (training):
   forward filter + RTS smoother; online: the forward filter.
3. RLS, Eq. 4: u = [dx (mm), dx_dot (mm/s)], d = df_hat (N) -> k_hat (N/mm), c_hat (N s/mm).
4. Contact depth x_c = max(0, depth - rest_plane_mm) (mm), the rest plane fitted on the training
   demonstrations (``fit_rest_plane``: the knee of a hinge through the low-force loading samples).
   The force at a given deflection scales with the film's stiffness, and so does its tear force
   (f = s g(x), f_p = s g(x_p)): with x_c beside f_hat the risk ratio is nearly stiffness-free.

The state model starts from its stationary covariance, so the gains are constant from the first
sample (see ``models.kalman``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.signal import lfilter

from core.errors import UnknownNameError
from models.kalman import GainSequence, KalmanFilterStream, StateSpaceModel, gain_sequence, kalman_filter, rts_smoother, stationary_covariance
from models.rls import RLSStream, regressor_scale, rls_batch

# the paper's six features: what a model uses unless its config names others (``model.features``)
PAPER_FEATURES = ("f_hat", "df_hat", "v", "a", "k_hat", "c_hat")
# every column the front end computes, in order (the paper's six first, so the first six columns of an
# array are the paper's features whatever is appended)
FEATURES = (*PAPER_FEATURES, "x_c")


def feature_columns(names: list[str] | tuple[str, ...] | None) -> list[int]:
    """Column indices of feature ``names`` (None: the paper's six); an unknown name is refused."""
    names = list(PAPER_FEATURES if names is None else names)
    unknown = [f for f in names if f not in FEATURES]
    if unknown or not names:
        raise UnknownNameError(f"unknown feature '{unknown[0] if unknown else ''}' in model.features; valid: {', '.join(FEATURES)}")
    return [FEATURES.index(f) for f in names]


@dataclass(frozen=True)
class FrontEndParams:
    """Everything the front end needs; the fitted values (k_bar, c_bar, rls_scale) travel with a model."""

    sample_rate_hz: float = 1000.0
    q_force: float = 1e-5        # N^2 per sample, process noise of f
    q_rate: float = 1e-6         # (N / sample)^2 per sample, process noise of f_dot
    r: float = 0.0036            # N^2, measurement noise (0.06 N SD)
    k_bar: float = 1.0           # N/mm, prior elasticity in B
    c_bar: float = 0.004         # N s/mm, prior viscosity in B
    lam: float = 0.9             # RLS forgetting factor (the paper's 0.9)
    p0: float = 1.0              # RLS P0 = p0 * I
    rls_scale: tuple[float, float] = (1.0, 1.0)
    trace_max: float = 1e4
    rls_gate: float = 0.0        # RLS excitation gate on |u / rls_scale| (0: the paper's plain RLS; models/rls.py)
    velocity_cutoff_hz: float = 30.0
    rest_plane_mm: float = 0.0   # depth of the film's rest plane (x_c = depth beyond it); fitted by fit_front_end

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["rls_scale"] = list(self.rls_scale)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "FrontEndParams":
        d = dict(d)
        d["rls_scale"] = tuple(float(v) for v in d.get("rls_scale", (1.0, 1.0)))
        return cls(**{k: v for k, v in d.items() if k in cls.__dataclass_fields__})

    @property
    def beta(self) -> float:
        """Coefficient of the one-pole low-pass of v and a."""
        return 1.0 - math.exp(-2 * math.pi * self.velocity_cutoff_hz / self.sample_rate_hz)

    def state_model(self, f0: float = 0.0) -> StateSpaceModel:
        """Eq. 1-2 with P0 the stationary covariance (cached: it depends on Q and R only)."""
        A, H, Q, R, P0 = _paper_matrices(self.q_force, self.q_rate, self.r)
        return StateSpaceModel(A, H, Q, R, np.array([f0, 0.0]), P0)

    def B(self) -> np.ndarray:
        """Eq. 1's B in per-sample units: c per (mm / sample) is c_bar * fs."""
        c = self.c_bar * self.sample_rate_hz
        return np.array([[self.k_bar, c, 0.0], [0.0, self.k_bar, c]])


@lru_cache(maxsize=32)
def _paper_matrices(q_force: float, q_rate: float, r: float) -> tuple[np.ndarray, ...]:
    A = np.array([[1.0, 1.0], [0.0, 1.0]])
    H = np.array([[1.0, 0.0]])
    Q = np.diag([q_force, q_rate])
    R = np.array([[r]])
    out = (A, H, Q, R, stationary_covariance(A, H, Q, R))
    for m in out:
        m.setflags(write=False)
    return out


def kinematics(depth_mm: np.ndarray, p: FrontEndParams) -> tuple[np.ndarray, np.ndarray]:
    """Velocity (mm/s) and acceleration (mm/s^2) of the instrument, causal, (T,) each."""
    fs, b = p.sample_rate_hz, p.beta
    x = np.asarray(depth_mm, dtype=float)
    v_raw = np.diff(x, prepend=x[:1]) * fs
    v = lfilter([b], [1.0, -(1.0 - b)], v_raw)
    a_raw = np.diff(v, prepend=0.0) * fs
    a = lfilter([b], [1.0, -(1.0 - b)], a_raw)
    return v, a


def control_offsets(depth_mm: np.ndarray, v: np.ndarray, a: np.ndarray, p: FrontEndParams) -> np.ndarray:
    """B u[k] for the transition k -> k+1, u = per-sample differences of (x, x_dot, x_ddot); (T, 2)."""
    fs = p.sample_rate_hz
    u = np.zeros((len(depth_mm), 3))
    u[:-1, 0] = np.diff(depth_mm)
    u[:-1, 1] = np.diff(v) / fs
    u[:-1, 2] = np.diff(a) / fs**2
    return u @ p.B().T


@dataclass
class FrontEnd:
    """Batch front end with the data-independent Kalman gains computed once."""

    params: FrontEndParams
    _gains: GainSequence | None = None

    def gains(self, n: int) -> GainSequence:
        if self._gains is None:
            self._gains = gain_sequence(self.params.state_model(), max(n, 2))
        return self._gains

    def force_estimate(self, force_N: np.ndarray, depth_mm: np.ndarray, smooth: bool = True) -> np.ndarray:
        """f_hat (T,): RTS-smoothed (``smooth``) or forward-filtered force."""
        p = self.params
        z = np.asarray(force_N, dtype=float)
        v, a = kinematics(depth_mm, p)
        d = control_offsets(np.asarray(depth_mm, dtype=float), v, a, p)
        model = replace(p.state_model(), m0=np.array([z[0], 0.0]))
        g = self.gains(len(z))
        s = rts_smoother(model, z, d, g) if smooth else kalman_filter(model, z, d, g).means
        return s[:, 0]

    def features(self, force_N: np.ndarray, depth_mm: np.ndarray, smooth: bool = True) -> np.ndarray:
        """(T, 7) features in ``FEATURES`` order."""
        p = self.params
        x = np.asarray(depth_mm, dtype=float)
        v, a = kinematics(x, p)
        f_hat = self.force_estimate(force_N, x, smooth)
        df = np.diff(f_hat, prepend=f_hat[:1])
        u = np.stack([np.diff(x, prepend=x[:1]), np.diff(v, prepend=0.0)], axis=1)
        w = rls_batch(u, df, p.lam, p.p0, p.rls_scale, p.trace_max, p.rls_gate)
        return np.stack([f_hat, df, v, a, w[:, 0], w[:, 1], contact_depth(x, p.rest_plane_mm)], axis=1)


def contact_depth(depth_mm: np.ndarray | float, rest_plane_mm: float) -> np.ndarray:
    """Depth beyond the rest plane, 0 before contact (mm), same shape as ``depth_mm``."""
    return np.maximum(np.asarray(depth_mm, dtype=float) - rest_plane_mm, 0.0)


class FrontEndStream:
    """The online front end: ``update(force, depth) -> (7,) features`` with the forward filter,
    identical to ``FrontEnd.features(..., smooth=False)`` on the same stream."""

    def __init__(self, params: FrontEndParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        p = self.params
        self._kf = KalmanFilterStream(p.state_model())
        self._rls = RLSStream(p.lam, p.p0, p.rls_scale, p.trace_max, p.rls_gate)
        self._b = p.beta
        self._fs = p.sample_rate_hz
        c = p.c_bar * p.sample_rate_hz
        self._k, self._c = p.k_bar, c
        self._x = self._v = self._a = self._f = None

    def update(self, force_N: float, depth_mm: float) -> tuple[float, float, float, float, float, float, float]:
        fs, b = self._fs, self._b
        x = float(depth_mm)
        if self._x is None:
            v = b * 0.0
            a = b * (v * fs)
            self._kf.m1 = float(force_N)
            f = self._kf.update(float(force_N), (0.0, 0.0))
            dx = dv = 0.0
            df = 0.0
        else:
            v = self._v + b * ((x - self._x) * fs - self._v)
            a = self._a + b * ((v - self._v) * fs - self._a)
            dx, dv, da = x - self._x, v - self._v, a - self._a
            k, c = self._k, self._c
            offset = (k * dx + c * dv / fs, k * dv / fs + c * da / fs**2)
            f = self._kf.update(float(force_N), offset)
            df = f - self._f
        kh, ch = self._rls.update(dx, dv, df)
        self._x, self._v, self._a, self._f = x, v, a, f
        return f, df, v, a, kh, ch, max(x - self.params.rest_plane_mm, 0.0)


def fit_rest_plane(recordings: list[tuple[np.ndarray, np.ndarray]], band_N: float = 0.3, velocity_cutoff_hz: float = 30.0,
                   sample_rate_hz: float = 1000.0, smooth_ms: float = 25.0, baseline_ms: float = 100.0) -> float | None:
    """Depth of the film's rest plane (mm), fitted per recording [(force N (T,), depth mm (T,))] and
    the median taken: a hinge f = b + k max(depth - x0, 0) by least squares (x0 on a grid over the
    samples' depths) through the loading samples (velocity > 0) whose force, averaged over a centred
    ``smooth_ms`` window, is at most ``band_N`` above its level in the first ``baseline_ms`` (the
    tool starts in free space). The offset b absorbs the strain gauges' bias; at small deflection
    the film's law is nearly linear (f = s (k1 x + k3 x^3), k3 x^2 << k1 there), so x0 is where
    contact begins. Offline, on training recordings only. None when no recording has 50 such
    samples with contact among them."""
    p = FrontEndParams(sample_rate_hz=sample_rate_hz, velocity_cutoff_hz=velocity_cutoff_hz)
    width = max(1, int(round(smooth_ms * sample_rate_hz / 1000.0)))
    n0 = max(1, int(round(baseline_ms * sample_rate_hz / 1000.0)))
    rests = []
    for force, depth in recordings:
        x = np.asarray(depth, dtype=float)
        z = uniform_filter1d(np.asarray(force, dtype=float), width, mode="nearest")
        v, _ = kinematics(x, p)
        keep = (v > 0) & (z <= np.median(z[:n0]) + band_N)
        x0 = _hinge_knee(x[keep], z[keep])
        if x0 is not None:
            rests.append(x0)
    return float(np.median(rests)) if rests else None


def _hinge_knee(x: np.ndarray, z: np.ndarray, n_grid: int = 200) -> float | None:
    """Knee x0 of the least-squares hinge z = b + k max(x - x0, 0) with k > 0 (None: under 50 samples
    or no knee with at least 10 samples on either side)."""
    if len(x) < 50:
        return None
    best, best_sse = None, np.inf
    xs = np.sort(x)
    for x0 in np.quantile(xs, np.linspace(0.02, 0.98, n_grid)):
        h = np.maximum(x - x0, 0.0)
        if (h > 0).sum() < 10 or (h == 0).sum() < 10:
            continue
        A = np.stack([np.ones_like(h), h], axis=1)
        coef, *_ = np.linalg.lstsq(A, z, rcond=None)
        sse = float(np.sum((A @ coef - z) ** 2))
        if coef[1] > 0 and sse < best_sse:
            best, best_sse = float(x0), sse
    return best


def fit_front_end(base: FrontEndParams, recordings: list[tuple[np.ndarray, np.ndarray]], contact_force_N: float = 0.3,
                  fit_impedance: bool = True, fit_scale: bool = True, fit_rest: bool = True) -> FrontEndParams:
    """Prior impedance (k_bar, c_bar: least squares of the measured force increments on dx and dv
    over contact samples), the RLS regressor scales and the rest plane (``fit_rest_plane``, force
    band up to ``contact_force_N``), from the pre-perforation part of the training recordings
    [(force (T,), depth (T,))]."""
    U, D = [], []
    for force, depth in recordings:
        x = np.asarray(depth, dtype=float)
        z = np.asarray(force, dtype=float)
        v, _ = kinematics(x, base)
        u = np.stack([np.diff(x, prepend=x[:1]), np.diff(v, prepend=0.0)], axis=1)
        dz = np.diff(z, prepend=z[:1])
        contact = z > contact_force_N
        U.append(u[contact])
        D.append(dz[contact])
    Uc, Dc = np.concatenate(U), np.concatenate(D)
    out = base
    if fit_scale and len(Uc):
        out = replace(out, rls_scale=regressor_scale(Uc))
    if fit_impedance and len(Uc) >= 10:
        coef, *_ = np.linalg.lstsq(Uc, Dc, rcond=None)
        out = replace(out, k_bar=float(max(0.0, coef[0])), c_bar=float(max(0.0, coef[1])))
    if fit_rest:
        rest = fit_rest_plane(recordings, contact_force_N, base.velocity_cutoff_hz, base.sample_rate_hz)
        if rest is not None:
            out = replace(out, rest_plane_mm=rest)
    return out
