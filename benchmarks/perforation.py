"""Perforation benchmarks (part of `make bench`), each a ratio measured in the same run:

1. Kalman filter + RTS smoother per sample: statsmodels' KalmanSmoother / ours (goal >= 10), and
   pykalman / ours, on the same demonstrations with the paper's model (Eq. 1-2, control input).
2. RLS per sample: padasip's FilterRLS / ours (lambda = 0.9, two regressors).
3. Online detector update (forward filter + RLS + SVM) per sample against the 1 ms sensor period,
   and the SVM's single-sample path: scikit-learn's SVC.predict / the compiled decision.
"""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import padasip
from pykalman import KalmanFilter
from statsmodels.tsa.statespace.kalman_smoother import KalmanSmoother

from datasets.perforation.datamodule import PerforationDataModule, RiskTaskSpec
from datasets.perforation.frontend import FrontEndParams, control_offsets, kinematics
from datasets.perforation.generate import simulate_store
from datasets.store import open_store
from models.kalman import rts_smoother
from models.perforation.risk_svm import RiskSVM
from models.rls import rls_batch
from pipelines.families.perforation.adapter import SVMFoldEstimator
from pipelines.families.perforation.online_detector import OnlineRiskDetector


def _best(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def bench_smoother(streams: list[tuple[np.ndarray, np.ndarray]], p: FrontEndParams, repeats: int) -> dict[str, float]:
    inputs = []
    for force, depth in streams:
        v, a = kinematics(depth, p)
        inputs.append((np.asarray(force, dtype=float), control_offsets(np.asarray(depth, dtype=float), v, a, p)))
    n = sum(len(z) for z, _ in inputs)

    def ours():
        for z, d in inputs:
            rts_smoother(replace(p.state_model(), m0=np.array([z[0], 0.0])), z, d)  # gains recomputed per recording

    def sm():
        for z, d in inputs:
            m = p.state_model()
            ks = KalmanSmoother(k_endog=1, k_states=2, k_posdef=2)
            ks.bind(z.reshape(1, -1))
            ks["design"], ks["obs_cov"], ks["transition"], ks["selection"], ks["state_cov"] = m.H, m.R, m.A, np.eye(2), m.Q
            ks["state_intercept"] = np.ascontiguousarray(d.T)
            ks.initialize_known(np.array([z[0], 0.0]), m.P0)
            ks.smooth()

    def pk():
        for z, d in inputs[:1]:
            m = p.state_model()
            KalmanFilter(transition_matrices=m.A, observation_matrices=m.H, transition_covariance=m.Q, observation_covariance=m.R,
                         transition_offsets=d[:-1], initial_state_mean=np.array([z[0], 0.0]), initial_state_covariance=m.P0).smooth(z)

    t_ours, t_sm = _best(ours, repeats), _best(sm, repeats)
    t_pk = _best(pk, 1) * n / len(inputs[0][0])  # pykalman is slow: one recording, scaled to all
    return {"ours_us": 1e6 * t_ours / n, "statsmodels_us": 1e6 * t_sm / n, "pykalman_us": 1e6 * t_pk / n,
            "ratio_statsmodels": t_sm / t_ours, "ratio_pykalman": t_pk / t_ours, "samples": n}


def bench_rls(n: int) -> dict[str, float]:
    rng = np.random.default_rng(0)
    U = rng.normal(size=(n, 2)) * np.array([0.01, 0.1])
    d = U @ np.array([1.2, 0.004]) + rng.normal(0, 1e-3, n)
    t0 = time.perf_counter()
    ours = rls_batch(U, d, 0.9, 1.0, (0.01, 0.1))
    t_ours = time.perf_counter() - t0
    scale = np.array([0.01, 0.1])
    f = padasip.filters.FilterRLS(2, mu=0.9, eps=1.0, w="zeros")  # P0 = I on the same scaled regressors
    t0 = time.perf_counter()
    _, _, w_pa = f.run(d, U / scale)
    t_pa = time.perf_counter() - t0
    # padasip's w[k] is the weight before sample k's update; ours after it
    agree = float(np.abs(ours[:-1] * scale - w_pa[1:]).max() / np.abs(ours * scale).max())
    return {"ours_us": 1e6 * t_ours / n, "padasip_us": 1e6 * t_pa / n, "ratio": t_pa / t_ours, "rel_diff": agree}


def bench_detector(store_path: Path, steps: int) -> dict[str, float]:
    store = open_store(store_path)
    ids = store.recording_ids
    dm = PerforationDataModule(store, ids[1:], [], ids[:1], RiskTaskSpec(train_step=4), FrontEndParams(), train_features="filter")
    dm.setup()
    svm = RiskSVM()
    SVMFoldEstimator(svm).fit_fold(dm)
    det = OnlineRiskDetector(dm.front_end, svm)
    force, depth = store.read(ids[0], "force").tolist(), store.read(ids[0], "depth").tolist()
    steps = min(steps, len(force))
    lat = np.empty(steps)
    for i in range(steps):
        t0 = time.perf_counter()
        det.update(force[i], depth[i])
        lat[i] = time.perf_counter() - t0
    X, _, _, _ = dm.arrays("test", online=True)
    Xs = X[: min(400, len(X))]
    cols = svm.columns   # the front-end columns the SVM reads (the paper's six), as the fold's estimator sets them
    t0 = time.perf_counter()
    ref = [int(svm.svc.predict(svm.scaler.transform(x[None, cols]))[0]) for x in Xs]
    t_sk = (time.perf_counter() - t0) / len(Xs)
    t0 = time.perf_counter()
    fast = [svm.predict_one(x) for x in Xs]
    t_c = (time.perf_counter() - t0) / len(Xs)
    agreement = float(np.mean(np.array(ref) == np.array(fast)))
    full_agree = float(np.mean(svm.compiled.predict(X[:, cols]) == svm.predict(X)))
    return {"mean_ms": 1e3 * lat.mean(), "p99_ms": 1e3 * np.percentile(lat, 99), "ratio_to_budget": lat.mean() / 1e-3,
            "sklearn_ms": 1e3 * t_sk, "compiled_ms": 1e3 * t_c, "svc_ratio": t_sk / t_c, "n_sv": svm.n_support,
            "agreement": min(agreement, full_agree)}


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    demos, repeats, rls_n, steps = (4, 1, 5_000, 1_000) if quick else (8, 5, 100_000, 7_000)
    store_path = simulate_store(tmp / "perforation_bench.h5", demos, 4, seed=5, progress=False)
    store = open_store(store_path)
    streams = [(store.read(r, "force"), store.read(r, "depth")) for r in store.recording_ids]
    rows = []
    r = bench_smoother(streams, FrontEndParams(), repeats)
    rows.append(("statsmodels KalmanSmoother / ours (filter+RTS)", r["ratio_statsmodels"], ">= 10",
                 f"{r['statsmodels_us']:.3f} vs {r['ours_us']:.3f} us/sample over {r['samples']} samples"))
    rows.append(("pykalman smoother / ours (filter+RTS)", r["ratio_pykalman"], ">= 1 (higher is better)",
                 f"{r['pykalman_us']:.2f} vs {r['ours_us']:.3f} us/sample"))
    r = bench_rls(rls_n)
    rows.append(("padasip FilterRLS / ours (RLS, lambda 0.9)", r["ratio"], ">= 1 (higher is better)",
                 f"{r['padasip_us']:.2f} vs {r['ours_us']:.2f} us/sample; weights agree to {r['rel_diff']:.1e}"))
    r = bench_detector(store_path, steps)
    rows.append(("online detector update / 1 ms sensor period", r["ratio_to_budget"], "<= 0.1",
                 f"mean {r['mean_ms']:.4f} ms, p99 {r['p99_ms']:.4f} ms"))
    rows.append(("SVC.predict one sample / compiled decision", r["svc_ratio"], ">= 5 (compiled <= 0.1 ms)",
                 f"{r['sklearn_ms']:.3f} vs {r['compiled_ms']:.4f} ms, {r['n_sv']} support vectors, same level for {100 * r['agreement']:.2f} %"))
    return rows
