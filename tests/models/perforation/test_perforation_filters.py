"""Kalman filter / RTS smoother with control input against statsmodels and pykalman (test-only
references), RLS against the closed-form exponentially weighted least squares, RLS stability,
the streaming front end against the batch one."""

from __future__ import annotations

import numpy as np
import pytest
from pykalman import KalmanFilter
from statsmodels.tsa.statespace.kalman_smoother import KalmanSmoother

from datasets.perforation.frontend import FrontEnd, FrontEndParams, FrontEndStream, control_offsets, kinematics
from models.kalman import KalmanFilterStream, StateSpaceModel, kalman_filter, linear_recursion, rts_smoother, stationary_covariance
from models.rls import RLSStream, rls_batch

A = np.array([[1.0, 1.0], [0.0, 1.0]])
H = np.array([[1.0, 0.0]])


def paper_model(P0: np.ndarray | None = None, q=(1e-5, 1e-6), r=0.0036) -> StateSpaceModel:
    Q, R = np.diag(q), np.array([[r]])
    return StateSpaceModel(A, H, Q, R, np.array([0.3, 0.0]), stationary_covariance(A, H, Q, R) if P0 is None else P0)


def stream(T: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    f = np.cumsum(np.cumsum(rng.normal(0, 1e-4, T))) + 0.3
    z = f + rng.normal(0, 0.06, T)
    d = np.stack([rng.normal(0, 0.01, T), rng.normal(0, 1e-3, T)], axis=1)
    return z, d


def statsmodels_smoother(model: StateSpaceModel, z: np.ndarray, d: np.ndarray):
    ks = KalmanSmoother(k_endog=1, k_states=2, k_posdef=2)
    ks.bind(z.reshape(1, -1))
    ks["design"], ks["obs_cov"], ks["transition"] = model.H, model.R, model.A
    ks["selection"], ks["state_cov"] = np.eye(2), model.Q
    ks["state_intercept"] = np.ascontiguousarray(d.T)  # intercept at t drives the transition t -> t + 1
    ks.initialize_known(model.m0, model.P0)
    return ks.smooth()


@pytest.mark.parametrize("p0", ["stationary", "diffuse"])
def test_filter_and_smoother_match_statsmodels(p0):
    model = paper_model(None if p0 == "stationary" else np.diag([1.0, 0.1]))
    z, d = stream(3000)
    ref = statsmodels_smoother(model, z, d)
    ours_f = kalman_filter(model, z, d)
    ours_s = rts_smoother(model, z, d)
    np.testing.assert_allclose(ours_f.means, ref.filtered_state.T, atol=1e-9)
    np.testing.assert_allclose(ours_s, ref.smoothed_state.T, atol=1e-9)
    if p0 == "diffuse":
        assert ours_f.gains.n_transient > 10  # the transient loop is exercised too


def test_smoother_matches_pykalman_with_transition_offsets():
    model = paper_model(np.diag([0.5, 0.05]))
    z, d = stream(800, seed=3)
    kf = KalmanFilter(transition_matrices=model.A, observation_matrices=model.H, transition_covariance=model.Q,
                      observation_covariance=model.R, transition_offsets=d[:-1], initial_state_mean=model.m0,
                      initial_state_covariance=model.P0)
    means, _ = kf.smooth(z)
    np.testing.assert_allclose(rts_smoother(model, z, d), means, atol=1e-8)
    filt, _ = kf.filter(z)
    np.testing.assert_allclose(kalman_filter(model, z, d).means, filt, atol=1e-8)


def test_control_input_is_not_ignored():
    """A constant offset shifts the estimate: the smoother must use B u (filterpy's would not)."""
    model = paper_model()
    z, d = stream(500)
    without = rts_smoother(model, z, np.zeros_like(d))
    with_u = rts_smoother(model, z, d + np.array([0.01, 0.0]))
    assert np.abs(with_u - without).max() > 1e-3


def test_streaming_filter_equals_batch():
    model = paper_model(np.diag([1.0, 0.1]))
    z, d = stream(2000, seed=5)
    kf = KalmanFilterStream(model)
    out = [kf.update(z[k], d[k - 1] if k else (0.0, 0.0)) for k in range(len(z))]
    np.testing.assert_allclose(out, kalman_filter(model, z, d).means[:, 0], atol=1e-10)


def test_linear_recursion_against_loop():
    rng = np.random.default_rng(1)
    for F in (np.array([[0.8, 0.1], [-0.3, 0.7]]), np.array([[0.5, 0.0], [0.2, 0.9]]), np.array([[0.9, 1.0], [0.0, 0.9]])):
        g = rng.normal(size=(400, 2))
        m, ref = np.array([1.0, -1.0]), []
        for row in g:
            m = F @ m + row
            ref.append(m)
        np.testing.assert_allclose(linear_recursion(F, g, np.array([1.0, -1.0])), np.array(ref), atol=1e-9)


def closed_form_ewls(U: np.ndarray, d: np.ndarray, lam: float, p0: float) -> np.ndarray:
    """w_n = (lam^n P0^-1 + sum lam^(n-i) u_i u_i^T)^-1 sum lam^(n-i) u_i d_i, for every n."""
    out = []
    for n in range(1, len(d) + 1):
        wts = lam ** np.arange(n - 1, -1, -1)
        R = lam**n * np.eye(2) / p0 + (U[:n].T * wts) @ U[:n]
        r = (U[:n].T * wts) @ d[:n]
        out.append(np.linalg.solve(R, r))
    return np.array(out)


@pytest.mark.parametrize("scale", [(1.0, 1.0), (0.01, 0.1)])
def test_rls_equals_closed_form_weighted_least_squares(scale):
    rng = np.random.default_rng(2)
    U = rng.normal(size=(300, 2)) * np.array(scale)
    d = U @ np.array([1.5, 0.02]) + rng.normal(0, 0.01, 300)
    ours = rls_batch(U, d, lam=0.9, p0=1.0, scale=scale, trace_max=1e300)
    # P0 = I lives in the scaled coordinates: compare there
    ref_scaled = closed_form_ewls(U / np.array(scale), d, 0.9, 1.0)
    np.testing.assert_allclose(ours * np.array(scale), ref_scaled, rtol=1e-7, atol=1e-9)


def test_rls_stays_stable_over_100k_samples_with_holds():
    """lambda = 0.9 with long stretches without excitation (the instrument held still)."""
    rng = np.random.default_rng(4)
    T = 100_000
    U = rng.normal(size=(T, 2)) * np.array([0.01, 0.1])
    for start in range(5_000, T, 20_000):
        U[start : start + 8_000] = 0.0  # 8 s still: 0.9^-8000 would overflow any float
    k, c = 1.2, 0.004
    d = U @ np.array([k, c]) + rng.normal(0, 1e-4, T) * (np.abs(U[:, 0]) > 0)
    rls = RLSStream(0.9, 1.0, (0.01, 0.1), trace_max=1e4)
    w = np.empty((T, 2))
    for i in range(T):
        w[i] = rls.update(U[i, 0], U[i, 1], d[i])
        if i % 997 == 0:
            P = rls.P
            assert np.all(np.isfinite(P)) and np.allclose(P, P.T)
            assert np.linalg.eigvalsh(P).min() > 0 and np.trace(P) <= 1e4 * (1 + 1e-12)
    assert np.all(np.isfinite(w))
    assert abs(w[-1, 0] - k) < 0.05 * k  # tracks the true elasticity at the end of an excited stretch


def test_textbook_rls_update_blows_up_where_ours_does_not():
    """The unbounded textbook covariance update at lambda = 0.9 overflows during a hold."""
    P = np.eye(2)
    lam = 0.9
    u = np.zeros(2)
    with np.errstate(over="ignore", invalid="ignore"):
        for _ in range(8_000):
            K = P @ u / (lam + u @ P @ u)
            P = (np.eye(2) - np.outer(K, u)) @ P / lam
    assert not np.all(np.isfinite(P))
    rls = RLSStream(0.9)
    for _ in range(8_000):
        rls.update(0.0, 0.0, 0.0)
    assert np.all(np.isfinite(rls.P))


def test_frontend_stream_equals_batch_forward_filter():
    from datasets.perforation.generate import simulate_demonstration

    arrays, meta = simulate_demonstration(11, 2)
    p = FrontEndParams(k_bar=0.7, c_bar=0.002, rls_scale=(0.01, 0.1))
    batch = FrontEnd(p).features(arrays["force"], arrays["depth"], smooth=False)
    st = FrontEndStream(p)
    online = np.array([st.update(f, x) for f, x in zip(arrays["force"].tolist(), arrays["depth"].tolist(), strict=True)])
    np.testing.assert_allclose(online, batch, rtol=1e-8, atol=1e-8)


def test_kinematics_and_offsets_by_hand():
    p = FrontEndParams(sample_rate_hz=100.0, velocity_cutoff_hz=1e9, k_bar=2.0, c_bar=0.5)  # beta = 1: no low-pass
    x = np.array([0.0, 0.1, 0.3, 0.6])
    v, a = kinematics(x, p)
    np.testing.assert_allclose(v, [0.0, 10.0, 20.0, 30.0])
    np.testing.assert_allclose(a, [0.0, 1000.0, 1000.0, 1000.0])
    d = control_offsets(x, v, a, p)
    # row 0: k dx + c fs (dv / fs) = 2 * 0.1 + 0.5 * 10 ; row k dv / fs + c fs (da / fs^2)
    np.testing.assert_allclose(d[0], [2 * 0.1 + 0.5 * 10.0, 2 * 10.0 / 100 + 0.5 * 1000.0 / 100])
    np.testing.assert_allclose(d[-1], [0.0, 0.0])


def test_gated_rls_holds_its_estimate_without_excitation():
    """Excitation gate: over a hold whose regressors are only noise the gated estimate keeps the value
    of the last excited sample exactly, while the plain RLS (the reference, gate 0) keeps updating and
    wanders off; with excitation both are the same RLS (identical weights)."""
    rng = np.random.default_rng(7)
    scale = (0.01, 0.1)
    excited = rng.normal(size=(2_000, 2)) * np.array(scale)
    still = rng.normal(size=(2_000, 2)) * np.array(scale) * 1e-3          # the instrument held: encoder / filter noise only
    U = np.vstack([excited, still])
    d = U @ np.array([1.2, 0.004]) + rng.normal(0, 2e-3, len(U)) * np.r_[np.zeros(2_000), np.ones(2_000)]   # force noise dominates
    plain = rls_batch(U, d, 0.9, 1.0, scale, 1e4, gate=0.0)
    gated = rls_batch(U, d, 0.9, 1.0, scale, 1e4, gate=0.05)
    np.testing.assert_allclose(gated[:2_000], plain[:2_000])                  # excited: the same estimator
    assert np.all(gated[2_000:] == gated[1_999])                               # held exactly
    assert abs(gated[-1, 0] - 1.2) < 0.05 * 1.2
    assert np.max(np.abs(plain[2_000:, 0] - plain[1_999, 0])) > 0.5            # the plain one fits the noise
    stream = RLSStream(0.9, 1.0, scale, 1e4, gate=0.05)
    assert np.allclose([stream.update(*u, t) for u, t in zip(U, d, strict=True)], gated)
    with pytest.raises(ValueError, match="gate"):
        RLSStream(gate=-1.0)
