"""Palpation, issue 10: inputs that do not encode the target (an accelerometer of the instrument's
motion only, a dimple shaded from its geometry under a per-recording light and camera, tissue
appearance that varies between recordings), the trivial baselines (training mean, ridge on IMU,
ridge on grey thumbnails) with alpha chosen on validation, and the tables' baseline rows, margins,
pre-registered reference and the mixed-model test of Table IV."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from sklearn.linear_model import Ridge
from sklearn.metrics import r2_score

from datasets.palpation.datamodule import InputSpec, PalpationDataModule, grey_thumbnails
from datasets.palpation.generate import recording_plan, simulate_store
from datasets.palpation.scene import TROCARS_MM, Viewing, draw_viewing
from datasets.palpation.sensors import GRAVITY, IMU_OUTSIDE_MM, _body_frames, imu_readings, render_frames
from datasets.palpation.sequences import SequenceSpec
from datasets.palpation.tissue import TISSUES, tissue_field
from datasets.store.reader import open_store
from models.palpation.baselines import PalpationBaseline, lagged, ridge_fit
from pipelines.families.palpation.tables import FoldRun, TableSettings, mixed_model_p, summary_table, write_experiment_tables

# -- the simulator ---------------------------------------------------------------------------------


def test_accelerometer_is_the_specific_force_of_the_imu_motion():
    """The accelerometer is R^T (p'' - g) of the IMU's own position, computed here analytically for
    a sinusoidal tip motion, to within the sensor noise: no force term exists to leak."""
    rate, T = 500.0, 1000
    t = np.arange(T) / rate
    w = 2 * math.pi * 1.5
    tip = np.stack([20 + 8 * np.sin(w * t), -10 + 5 * np.cos(w * t), 4 * np.sin(2 * w * t)], axis=1)
    acc = imu_readings(tip, "right", rate, np.random.default_rng(0))[:, :3]
    # independent: the IMU position on the shaft line, differentiated with the analytic tip derivatives
    trocar = TROCARS_MM["right"]
    d1 = np.stack([8 * w * np.cos(w * t), -5 * w * np.sin(w * t), 8 * w * np.cos(2 * w * t)], axis=1)
    d = tip - trocar
    n = np.linalg.norm(d, axis=1, keepdims=True)
    s = d / n
    # s = d / |d|: s' = (d' - s (s . d')) / |d|; s'' by finite differences of the analytic s' is enough
    s1 = (d1 - s * np.sum(s * d1, axis=1, keepdims=True)) / n
    s2 = np.gradient(s1, 1 / rate, axis=0)
    p2 = -IMU_OUTSIDE_MM * s2 / 1000.0
    R = _body_frames(s)
    ref = np.einsum("tji,tj->ti", R, p2 - GRAVITY)
    inner = slice(5, T - 5)  # the simulator's finite differences are one-sided at the ends
    resid = acc[inner] - ref[inner]
    assert np.abs(resid.mean(0)).max() < 0.01 and resid.std() == pytest.approx(0.03, rel=0.2)  # white noise of 0.03 m/s^2
    assert np.ptp(ref[:, 0]) > 0.3  # the motion is well above the noise: the test can see a wrong derivative


def _dimple(depth: float, viewing: Viewing, size: int = 48) -> np.ndarray:
    """Mean absolute change (0-255) of a frame when the tip at the centre presses ``depth`` mm,
    outside the tip's own footprint, noise-free (same rng for both frames)."""
    field = tissue_field("T250")
    flat = render_frames({"right": np.array([[0.0, 0.0, -1e-6]])}, field, size, np.random.default_rng(3), viewing)[0].astype(float)
    pressed = render_frames({"right": np.array([[0.0, 0.0, -depth]])}, field, size, np.random.default_rng(3), viewing)[0].astype(float)
    return np.abs(pressed - flat).mean()


def test_dimple_shading_is_non_linear_in_depth_and_depends_on_light_and_distance():
    view = Viewing(light_zenith_rad=math.radians(45.0), camera_distance_mm=90.0)
    depths = np.array([1.0, 2.0, 4.0, 6.0, 8.0, 10.0])
    change = np.array([_dimple(d, view) for d in depths])
    assert np.all(np.diff(change) > 0)  # deeper shows more
    lin = stats.linregress(depths, change)
    assert lin.rvalue**2 < 0.995  # but not in proportion: a straight line does not describe it
    ratio = change / depths
    assert ratio.max() / ratio.min() > 1.3
    # the same depth looks different under another light and from another distance
    steep = _dimple(6.0, Viewing(light_zenith_rad=math.radians(15.0), camera_distance_mm=90.0))
    far = _dimple(6.0, Viewing(light_zenith_rad=math.radians(45.0), camera_distance_mm=130.0))
    assert steep < 0.7 * _dimple(6.0, view)
    assert far < 0.8 * _dimple(6.0, view)


def test_tissue_colour_does_not_name_the_tissue():
    """Leave-one-out nearest-centroid on the mean chromaticity of a frame: perfect with one fixed
    appearance per tissue (the old renderer), near chance with the per-recording viewing."""
    def colours(viewings: list[Viewing]) -> tuple[np.ndarray, np.ndarray]:
        X, y = [], []
        for k, name in enumerate(TISSUES):
            for i, v in enumerate(viewings):
                rest = {"right": np.array([[35.0, -30.0, 25.0]]), "left": np.array([[-35.0, -30.0, 25.0]])}
                f = render_frames(rest, tissue_field(name), 16, np.random.default_rng(i), v)[0].reshape(-1, 3).mean(0)
                X.append(f / f.sum())  # chromaticity: free of the overall brightness
                y.append(k)
        return np.array(X), np.array(y)

    def loo_accuracy(X: np.ndarray, y: np.ndarray) -> float:
        hits = 0
        for i in range(len(y)):
            keep = np.arange(len(y)) != i
            cents = np.stack([X[keep & (y == k)].mean(0) for k in range(len(TISSUES))])
            hits += int(np.argmin(np.linalg.norm(cents - X[i], axis=1)) == y[i])
        return hits / len(y)

    rng = np.random.default_rng(0)
    assert loo_accuracy(*colours([Viewing()] * 10)) == 1.0
    assert loo_accuracy(*colours([draw_viewing(rng) for _ in range(10)])) < 0.6  # chance: 0.25


def test_viewing_is_drawn_per_recording_and_motion_is_unchanged_by_it():
    from datasets.palpation.simulator import simulate_recording

    a, meta_a = simulate_recording("T150", "left", "O2", 2.0, 11)
    b, meta_b = simulate_recording("T150", "left", "O2", 2.0, 12)
    assert meta_a["camera_distance_mm"] != meta_b["camera_distance_mm"]
    assert 75.0 <= meta_a["camera_distance_mm"] <= 130.0 and 15.0 <= meta_a["light_zenith_deg"] <= 60.0
    again, _ = simulate_recording("T150", "left", "O2", 2.0, 11)
    np.testing.assert_array_equal(again["frames"], a["frames"])
    np.testing.assert_array_equal(again["imu_left"], a["imu_left"])


# -- baselines -------------------------------------------------------------------------------------


def test_ridge_fit_and_lags_against_sklearn():
    rng = np.random.default_rng(0)
    X, Y = rng.normal(size=(200, 5)), rng.normal(size=(200, 2))
    W, b = ridge_fit(X, Y, 3.0)
    ref = Ridge(alpha=3.0).fit(X, Y)
    np.testing.assert_allclose(W, ref.coef_.T, atol=1e-10)
    np.testing.assert_allclose(b, ref.intercept_, atol=1e-10)
    x = np.arange(4.0)[:, None]
    np.testing.assert_array_equal(lagged(x, 1), [[0, 0, 1], [0, 1, 2], [1, 2, 3], [2, 3, 3]])


class FakeDM:
    """The datamodule interface the baselines read: ids and items."""

    def __init__(self, items: dict[str, dict], ids: dict[str, list[str]]) -> None:
        self.items, self.ids = items, ids


def _items(rng, n: int, prefix: str, noise: float, start: int = 0) -> dict[str, dict]:
    out = {}
    for i in range(n):
        imu = rng.normal(size=(50, 18)).astype(np.float32)
        y = (imu[:, :1] * 2.0 + 1.0 + noise * rng.normal(size=(50, 1))).astype(np.float32)
        out[f"{prefix}{i}"] = {"imu": imu, "modulus": 100.0 + i, "y": y, "grey": imu[:, :16], "rec": start + i}
    return out


def test_alpha_is_chosen_on_validation_and_test_does_not_change_it():
    rng = np.random.default_rng(1)
    train, val = _items(rng, 6, "tr", 0.3), _items(rng, 3, "va", 0.3, 6)
    test_a, test_b = _items(rng, 3, "te", 0.3, 9), _items(rng, 3, "te", 5.0, 9)  # same ids, very different test data
    fitted = []
    for test in (test_a, test_b):
        dm = FakeDM({**train, **val, **test}, {"train": list(train), "val": list(val), "test": list(test)})
        est = PalpationBaseline("ridge_imu", alphas=(1e4, 1.0, 1e-2), window=0)  # the first (the fallback) is not the best
        est.fit_fold(dm)
        fitted.append(est)
    assert fitted[0].state["alpha"] == fitted[1].state["alpha"]
    np.testing.assert_array_equal(fitted[0].state["W"], fitted[1].state["W"])
    # independently: the alpha with the lowest validation MSE of sklearn's Ridge on the same features
    est = fitted[0]
    feats = lambda it: est._features(it)  # noqa: E731 - the estimator's own standardisation
    Xtr = np.concatenate([feats(train[r]) for r in train])
    Ytr = np.concatenate([train[r]["y"] for r in train])
    Xva = np.concatenate([feats(val[r]) for r in val])
    Yva = np.concatenate([val[r]["y"] for r in val])
    mse = {a: np.mean((Ridge(alpha=a).fit(Xtr, Ytr.ravel()).predict(Xva) - Yva.ravel()) ** 2) for a in (1e-2, 1.0, 1e4)}
    assert est.state["alpha"] == min(mse, key=mse.get)
    preds = est.predict_fold(FakeDM({**train, **val, **test_a}, {"train": list(train), "val": list(val), "test": list(test_a)}))
    y = np.concatenate([p["y"][0].numpy() for p in preds])
    p = np.concatenate([p["pred"][0].numpy() for p in preds])
    assert r2_score(y, p) > 0.9 and [int(q["rec"][0]) for q in preds] == [9, 10, 11]


def test_mean_baseline_and_save_load(tmp_path):
    rng = np.random.default_rng(2)
    train, test = _items(rng, 4, "tr", 0.3), _items(rng, 2, "te", 0.3, 4)
    dm = FakeDM({**train, **test}, {"train": list(train), "val": [], "test": list(test)})
    est = PalpationBaseline("mean")
    est.fit_fold(dm)
    mean = np.concatenate([train[r]["y"] for r in train]).mean(0)
    pred = est.predict_fold(dm)[0]["pred"][0].numpy()
    np.testing.assert_allclose(pred, np.tile(mean, (50, 1)), rtol=1e-6)
    ridge = PalpationBaseline("ridge_grey", window=1)
    ridge.fit_fold(dm)  # no validation recordings: the first alpha
    assert ridge.state["alpha"] == ridge.alphas[0]
    back = PalpationBaseline.load(ridge.save(tmp_path / "b.pkl"))
    np.testing.assert_allclose(back.predict(test["te0"]), ridge.predict(test["te0"]))
    with pytest.raises(KeyError, match="valid: mean, ridge_imu, ridge_kinematics, ridge_grey"):
        PalpationBaseline("median")


def test_grey_thumbnails_are_area_means(tmp_path):
    frames = np.random.default_rng(0).integers(0, 256, size=(3, 3, 32, 32), dtype=np.uint8)
    g = grey_thumbnails(frames, 8)
    ref = frames.astype(float).mean(1).reshape(3, 8, 4, 8, 4).mean(axis=(2, 4)).reshape(3, 64) / 255.0
    np.testing.assert_allclose(g, ref, atol=1e-6)
    store = open_store(simulate_store(tmp_path / "p.h5", recording_plan(["O1"], 1)[:3], 2.0, 32, seed=0, progress=False))
    ids = store.recording_ids
    dm = PalpationDataModule(store, ids[:2], [], ids[2:], SequenceSpec(), InputSpec(video=False, imu=False, modulus=False, grey=8),
                             "resnet18", "none", 32, str(tmp_path / "cache"), progress=False)
    dm.setup()
    assert dm.items[ids[0]]["grey"].shape == (len(dm.items[ids[0]]["y"]), 64) and dm.items[ids[0]]["imu"] is None


# -- tables ----------------------------------------------------------------------------------------


def _runs(values: dict[str, list[float]], folds: list[str] | None = None) -> list[FoldRun]:
    runs = []
    for v, vals in values.items():
        for i, x in enumerate(vals):
            fold = (folds or [f"fold{j}" for j in range(len(vals))])[i]
            runs.append(FoldRun(v, fold, {"r2_fz": x, "rmse_fz": 1.0 - x, "val/r2_fz": x - 0.01}))
    return runs


def test_summary_marks_the_best_row_and_the_margin_over_the_strongest_baseline():
    net, ridge, mean = [0.50, 0.55, 0.60, 0.52], [0.40, 0.50, 0.45, 0.47], [0.0, -0.01, 0.0, -0.02]
    df, verdict = summary_table(_runs({"Net": net, "Ridge": ridge, "Mean": mean}), ("Ridge", "Mean"))
    row = df.set_index("model").loc["Net"]
    d = np.array(net) - np.array(ridge)
    p = stats.ttest_rel(net, ridge).pvalue
    assert row["strongest baseline"] == "Ridge" and row["best"] == "◀ best"
    assert row["margin R² Fz"] == f"{d.mean():+.3f} ± {d.std(ddof=1):.3f} (paired t, p = {p:.3g}, n = 4)"
    assert row["margin RMSE Fz [N]"].startswith(f"{d.mean():+.3f}")  # lower RMSE is better: the same sign
    assert "a model (Net)" in verdict
    df, verdict = summary_table(_runs({"Net": ridge, "Ridge": net}), ("Ridge",))
    assert "A trivial baseline wins: Ridge" in verdict and df.set_index("model").loc["Ridge (baseline)", "best"] == "◀ best"


def test_reference_is_preregistered_or_best_on_test_labelled():
    cfg = {"tables": {"reference": "B"}, "protocol": {"variants": {
        "A": {"overrides": []}, "B": {"overrides": ["model.temporal=gru"]},
        "Mean": {"overrides": ["model.estimator.kind=mean"]}, "N": {"overrides": ["model.estimator.kind=null"]}}}}
    s = TableSettings.from_config(cfg)
    assert s.baselines == ("Mean",)
    runs = _runs({"A": [0.6, 0.7], "B": [0.5, 0.5], "Mean": [0.9, 0.9]})
    ref, how = s.choose_reference(runs, "A")
    assert ref == "B" and "pre-registered" in how  # not the best on test
    ref, how = TableSettings("B", "best_on_test", ("Mean",)).choose_reference(runs, "A")
    assert ref == "A" and "selected on test" in how  # the best model, never a baseline
    ref, how = TableSettings("Z", baselines=("Mean",)).choose_reference(runs, "A")  # not run: labelled, never silent
    assert ref == "A" and "selected on test" in how and "'Z' was not run" in how
    with pytest.raises(KeyError, match="valid: preregistered, best_on_test"):
        TableSettings("A", "best_on_val")


def test_mixed_model_groups_by_operator():
    """The mixed model's p against statsmodels directly; and recordings that differ only by operator
    offsets (shared by both variants) are no evidence of a difference."""
    import statsmodels.formula.api as smf

    rng = np.random.default_rng(4)
    rows = []
    for op in range(4):
        for _ in range(5):
            base = rng.normal() + 2.0 * op
            rows.append({"variant": "b", "operator": f"O{op}", "rmse": base})
            rows.append({"variant": "m", "operator": f"O{op}", "rmse": base + 0.8 + 0.3 * rng.normal()})
    d = pd.DataFrame(rows)
    p = mixed_model_p(d, "b", "m", "rmse")
    ref = smf.mixedlm("rmse ~ is_other", d.assign(is_other=(d["variant"] == "m").astype(float)), groups=d["operator"]).fit(reml=True)
    assert p == pytest.approx(float(ref.pvalues["is_other"]), rel=1e-6) and p < 0.05
    assert np.isnan(mixed_model_p(d[d["variant"] == "b"], "b", "m", "rmse"))


def test_experiment_tables_write_the_summary_with_baselines(tmp_path):
    runs = _runs({"Dense-BiLSTM": [0.5, 0.6], "Ridge-IMU": [0.3, 0.4]})
    paths = write_experiment_tables("t2", runs, tmp_path, TableSettings("Dense-BiLSTM", baselines=("Ridge-IMU",)))
    summary = (tmp_path / "table2_architectures_summary.md").read_text()
    assert "Ridge-IMU (baseline)" in summary and "◀ best" in summary and "+0.200" in summary
    assert "pre-registered reference model (Dense-BiLSTM" in (tmp_path / "table2_architectures.md").read_text()
    assert len(paths) == 6
