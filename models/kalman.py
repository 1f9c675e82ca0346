"""Linear-Gaussian Kalman filter and Rauch-Tung-Striebel smoother with a known control input.

Model (a force-and-rate tracker with the commanded motion as input is the case n = 2, m = 1)::

    s[k+1] = A s[k] + d[k] + w[k],   w ~ N(0, Q)      d[k] = B u[k], the control offset
    z[k]   = H s[k] + v[k],          v ~ N(0, R)
    s[0]  ~ N(m0, P0)

``d[k]`` drives the transition from sample k to k+1 (the last row is unused).

Speed: the covariances, gains and smoother gains do not depend on the data. They are iterated
until they stop changing (relative change below ``tol``) and are constant from there on, where the
mean recursions are linear and time-invariant: ``m[k] = F m[k-1] + g[k]``. That recursion is run
mode by mode (F diagonalised, each mode a first-order IIR filter through ``scipy.signal.lfilter``),
so a long recording costs a few vectorised passes instead of a Python loop per sample. The first
samples (before the gains converge) and an F that cannot be diagonalised safely take the plain loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are
from scipy.signal import lfilter

from core.errors import ConfigError


@dataclass(frozen=True)
class StateSpaceModel:
    """Matrices of the model: A (n, n), H (m, n), Q (n, n), R (m, m), m0 (n,), P0 (n, n)."""

    A: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    m0: np.ndarray
    P0: np.ndarray

    @property
    def n(self) -> int:
        return self.A.shape[0]


@dataclass
class GainSequence:
    """Data-independent part of the filter: per-sample gains until ``n_transient``, then constant."""

    K: np.ndarray        # (n_transient + 1, n, m) filter gains; the last is the steady one
    P_filt: np.ndarray   # (n_transient + 1, n, n)
    P_pred: np.ndarray   # (n_transient + 1, n, n), P_pred[k] = covariance of s[k] given z[:k]
    n_transient: int     # index from which K, P_filt and P_pred are constant
    C: np.ndarray | None = None  # (n_transient + 1, n, n) smoother gains P_filt[k] A^T P_pred[k+1]^-1

    def at(self, name: str, k: int) -> np.ndarray:
        arr = getattr(self, name)
        return arr[min(k, self.n_transient)]


def gain_sequence(model: StateSpaceModel, n_samples: int, tol: float = 1e-13, max_transient: int = 100_000) -> GainSequence:
    """Iterate the Riccati recursion (Joseph form, kept symmetric) until it converges."""
    A, H, Q, R = model.A, model.H, model.Q, model.R
    n = model.n
    eye = np.eye(n)
    P_pred = np.array(model.P0, dtype=float)
    Ks, Pfs, Pps = [], [], []
    limit = min(n_samples, max_transient)
    for k in range(limit):
        S = H @ P_pred @ H.T + R
        K = np.linalg.solve(S.T, (P_pred @ H.T).T).T
        IKH = eye - K @ H
        P_filt = IKH @ P_pred @ IKH.T + K @ R @ K.T
        P_filt = 0.5 * (P_filt + P_filt.T)
        Ks.append(K)
        Pfs.append(P_filt)
        Pps.append(P_pred)
        P_next = A @ P_filt @ A.T + Q
        P_next = 0.5 * (P_next + P_next.T)
        if k > 0 and _close(K, Ks[-2], tol) and _close(P_filt, Pfs[-2], tol) and _close(P_pred, Pps[-2], tol):
            break
        P_pred = P_next
    # when not converged: exact up to the last computed gain (always, when n_samples <= max_transient)
    gs = GainSequence(np.array(Ks), np.array(Pfs), np.array(Pps), max(0, len(Ks) - 1))
    nxt = list(gs.P_pred[1:]) + [P_next]
    gs.C = np.array([np.linalg.solve(Pp.T, (Pf @ A.T).T).T for Pf, Pp in zip(gs.P_filt, nxt, strict=True)])
    return gs


def stationary_covariance(A: np.ndarray, H: np.ndarray, Q: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Steady-state prior covariance (the discrete algebraic Riccati equation): with it as P0 the
    gains are constant from the first sample."""
    P = solve_discrete_are(A.T, H.T, Q, R)
    return 0.5 * (P + P.T)


def _close(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    return bool(np.max(np.abs(a - b)) <= tol * max(1e-300, float(np.max(np.abs(a)))))


def linear_recursion(F: np.ndarray, g: np.ndarray, m_init: np.ndarray, cond_max: float = 1e6) -> np.ndarray:
    """Rows of ``m[k] = F m[k-1] + g[k]`` for k = 0..N-1 with ``m[-1] = m_init``; g (N, n) -> (N, n)."""
    N, n = g.shape
    if N == 0:
        return np.zeros((0, n))
    lam, V = np.linalg.eig(F)
    if np.linalg.cond(V) < cond_max:
        Vinv = np.linalg.inv(V)
        y0 = Vinv @ m_init
        real = np.isrealobj(F) and np.isrealobj(g)
        out = np.zeros((N, n)) if real else np.zeros((N, n), dtype=complex)
        cols = [np.ascontiguousarray(g[:, j]) for j in range(n)]
        done: set[int] = set()
        for i in range(n):
            if i in done:
                continue
            # a real system's complex modes come in conjugate pairs: filter one, take twice its real part
            pair = next((j for j in range(i + 1, n) if j not in done and abs(lam[j] - np.conj(lam[i])) < 1e-12), None) if real and lam[i].imag != 0 else None
            weight = 2.0 if pair is not None else 1.0
            if pair is not None:
                done.add(pair)
            # column-wise products: numpy's matmul with a (N, 2) x (2, 2) complex operand is slow
            w = sum(cols[j] * Vinv[i, j] for j in range(n))
            coef = lam[i].real if (real and lam[i].imag == 0) else lam[i]
            w = w.real if (real and lam[i].imag == 0) else w
            y = lfilter([1.0], [1.0, -coef], w, zi=np.array([coef * y0[i]]))[0]
            for j in range(n):
                out[:, j] += weight * (y * V[j, i]).real if real else y * V[j, i]
        return out
    out = np.empty((N, n))
    m = np.asarray(m_init, dtype=float)
    for k in range(N):
        m = F @ m + g[k]
        out[k] = m
    return out


@dataclass
class FilterResult:
    means: np.ndarray       # (T, n) filtered means m[k|k]
    pred_means: np.ndarray  # (T, n) predicted means m[k|k-1]
    gains: GainSequence


def kalman_filter(model: StateSpaceModel, z: np.ndarray, offsets: np.ndarray | None = None, gains: GainSequence | None = None) -> FilterResult:
    """Forward filter. ``z`` (T,) or (T, m) measurements; ``offsets`` (T, n) control offsets B u."""
    z = np.asarray(z, dtype=float).reshape(len(z), -1)
    T, n = len(z), model.n
    d = np.zeros((T, n)) if offsets is None else np.asarray(offsets, dtype=float).reshape(T, n)
    gs = gains or gain_sequence(model, T)
    A, H = model.A, model.H
    means = np.empty((T, n))
    preds = np.empty((T, n))
    m_pred = np.asarray(model.m0, dtype=float)
    n0 = min(T, gs.n_transient)
    for k in range(n0):
        preds[k] = m_pred
        K = gs.K[k]
        m = m_pred + K @ (z[k] - H @ m_pred)
        means[k] = m
        m_pred = A @ m + d[k]
    if n0 < T:
        K = gs.K[gs.n_transient]
        IKH = np.eye(n) - K @ H
        if n0 == 0:
            # m[0] = IKH m0 + K z[0]: write it as the recursion from a virtual m[-1] with A m[-1] + d = m0
            first = IKH @ m_pred + K @ z[0]
            means[0] = first
            preds[0] = m_pred
            start, m_prev = 1, first
        else:
            start, m_prev = n0, means[n0 - 1]
        F = IKH @ A
        g = (d[start - 1 : T - 1] @ IKH.T) + z[start:T] @ K.T
        means[start:] = linear_recursion(F, g, m_prev)
        preds[start:] = means[start - 1 : T - 1] @ A.T + d[start - 1 : T - 1]
    return FilterResult(means, preds, gs)


def rts_smoother(model: StateSpaceModel, z: np.ndarray, offsets: np.ndarray | None = None, gains: GainSequence | None = None) -> np.ndarray:
    """Forward filter + Rauch-Tung-Striebel backward pass: smoothed means (T, n)."""
    z = np.asarray(z, dtype=float).reshape(len(z), -1)
    T, n = len(z), model.n
    d = np.zeros((T, n)) if offsets is None else np.asarray(offsets, dtype=float).reshape(T, n)
    fr = kalman_filter(model, z, d, gains)
    gs, A = fr.gains, model.A
    out = np.empty((T, n))
    out[T - 1] = fr.means[T - 1]

    def smoother_gain(k: int) -> np.ndarray:
        return gs.at("C", k)

    n_c = gs.n_transient  # C[k] is constant for k >= n_c
    k_lo = max(0, min(n_c, T - 1))
    if k_lo < T - 1:
        C = smoother_gain(n_c)
        # samples T-2 down to k_lo, as reversed views (no fancy-index copies)
        h = fr.means[k_lo : T - 1][::-1] @ (np.eye(n) - C @ A).T - d[k_lo : T - 1][::-1] @ C.T
        out[k_lo : T - 1] = linear_recursion(C, h, out[T - 1])[::-1]
    for k in range(k_lo - 1, -1, -1):
        C = smoother_gain(k)
        out[k] = fr.means[k] + C @ (out[k + 1] - (A @ fr.means[k] + d[k]))
    return out


class KalmanFilterStream:
    """The forward filter one sample at a time (the online detector), for n = 2 states and m = 1
    measurement in plain floats; identical to ``kalman_filter`` on the same stream."""

    def __init__(self, model: StateSpaceModel) -> None:
        if model.n != 2 or model.H.shape != (1, 2):
            raise ConfigError("KalmanFilterStream handles 2 states and 1 measurement")
        self.model = model
        self.reset()

    def reset(self) -> None:
        m = self.model
        (self.a11, self.a12), (self.a21, self.a22) = m.A.tolist()
        self.h1, self.h2 = m.H[0].tolist()
        self.q11, self.q12, self.q22 = float(m.Q[0, 0]), float(m.Q[0, 1]), float(m.Q[1, 1])
        self.r = float(m.R[0, 0])
        self.m1, self.m2 = (float(v) for v in m.m0)
        self.p11, self.p12, self.p22 = float(m.P0[0, 0]), float(m.P0[0, 1]), float(m.P0[1, 1])
        self._started = False

    def update(self, z: float, offset: tuple[float, float]) -> float:
        """Measurement ``z`` of this sample; ``offset`` = B u of the transition from the previous
        sample to this one (ignored for the first sample). Returns the filtered first state."""
        if self._started:
            a11, a12, a21, a22 = self.a11, self.a12, self.a21, self.a22
            m1 = a11 * self.m1 + a12 * self.m2 + offset[0]
            m2 = a21 * self.m1 + a22 * self.m2 + offset[1]
            p11, p12, p22 = self.p11, self.p12, self.p22
            # A P A^T + Q
            t11 = a11 * p11 + a12 * p12
            t12 = a11 * p12 + a12 * p22
            t21 = a21 * p11 + a22 * p12
            t22 = a21 * p12 + a22 * p22
            n11 = t11 * a11 + t12 * a12 + self.q11
            n12 = t11 * a21 + t12 * a22 + self.q12
            n22 = t21 * a21 + t22 * a22 + self.q22
            self.m1, self.m2, self.p11, self.p12, self.p22 = m1, m2, n11, n12, n22
        self._started = True
        h1, h2 = self.h1, self.h2
        p11, p12, p22 = self.p11, self.p12, self.p22
        ph1 = p11 * h1 + p12 * h2
        ph2 = p12 * h1 + p22 * h2
        s = h1 * ph1 + h2 * ph2 + self.r
        k1, k2 = ph1 / s, ph2 / s
        innov = z - (h1 * self.m1 + h2 * self.m2)
        self.m1 += k1 * innov
        self.m2 += k2 * innov
        # Joseph form (I - K H) P (I - K H)^T + K R K^T, symmetric by construction
        i11, i12, i21, i22 = 1 - k1 * h1, -k1 * h2, -k2 * h1, 1 - k2 * h2
        u11 = i11 * p11 + i12 * p12
        u12 = i11 * p12 + i12 * p22
        u21 = i21 * p11 + i22 * p12
        u22 = i21 * p12 + i22 * p22
        self.p11 = u11 * i11 + u12 * i12 + k1 * k1 * self.r
        self.p12 = u11 * i21 + u12 * i22 + k1 * k2 * self.r
        self.p22 = u21 * i21 + u22 * i22 + k2 * k2 * self.r
        return self.m1
