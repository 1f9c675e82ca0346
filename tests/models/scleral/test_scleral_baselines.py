"""The scleral force baselines, their tuning on validation and the operating-point helpers, against
hand-computed values and scikit-learn."""

import numpy as np
import pandas as pd
import pytest
import torch
from sklearn.metrics import f1_score

from datasets.scleral.datamodule import WarningTaskSpec
from datasets.windows import WindowSpec
from models.registry import NETS
from models.scleral.baselines import InstantThresholdNet, KalmanForecastNet, LinearExtrapolationNet
from pipelines.families.scleral.evaluation import EventScoring, at_false_alarm_rate, cut_for_rate, evaluate_predictions, operating_curve
from pipelines.families.scleral.matching import alarms_per_min
from pipelines.families.scleral.tuning import best_f1_cut, tune_on_validation

FS = 200.0


def ramp_window(f0: float, slope: float, n: int = 20, step_s: float = 0.025) -> torch.Tensor:
    """(1, n, 3) window whose |F| rises linearly: f0 at the last sample, ``slope`` mN/s."""
    t = (np.arange(n) - (n - 1)) * step_s
    mag = f0 + slope * t
    return torch.tensor(np.stack([mag, np.zeros(n), mag], axis=1)[None], dtype=torch.float32)


def test_linear_extrapolation_scores_the_labelling_rule_on_the_forecast():
    # horizon 100 samples at 200 Hz = 0.5 s, fraction 0.1: the line is above the level for > 10 % of the
    # horizon exactly when its value at 0.45 s (rising) or 0.05 s (falling) is above it
    net = LinearExtrapolationNet(160.0, 0.1, 100, FS, step_s=0.025, fit_points=5)
    assert float(net.score(ramp_window(100.0, 200.0))) == pytest.approx(100.0 + 200.0 * 0.45, abs=1e-3)
    assert float(net.score(ramp_window(150.0, -100.0))) == pytest.approx(150.0 - 100.0 * 0.05, abs=1e-3)
    # logit (score - level) / scale: 190 mN forecast against 160 mN at 5 mN per unit
    assert float(net(ramp_window(100.0, 200.0))) == pytest.approx((190.0 - 160.0) / 5.0, abs=1e-3)
    # only the last fit_points samples count: a kink before them does not change the slope
    x = ramp_window(100.0, 200.0)
    x[0, :10, 2] = 0.0
    assert float(net.score(x)) == pytest.approx(190.0, abs=1e-3)
    assert NETS.build("linear_extrapolation", threshold_mN=160.0, fraction=0.1, horizon_samples=100, sample_rate_hz=FS,
                      step_s=0.025, fit_ms=200).fit_points == 9


def test_kalman_tracks_a_noiseless_ramp_and_threshold_reads_the_last_sample():
    kf = KalmanForecastNet(160.0, 0.1, 100, FS, step_s=0.025, accel_psd=1e4, meas_var=9.0)
    state = kf.state(ramp_window(120.0, 80.0)[:, :, 2])
    assert float(state[0, 0]) == pytest.approx(120.0, abs=1.0) and float(state[0, 1]) == pytest.approx(80.0, abs=8.0)
    th = InstantThresholdNet(150.0)
    x = ramp_window(149.0, 10.0)
    assert float(th.score(x)) == pytest.approx(149.0) and float(th(x)) < 0


def test_best_f1_cut_matches_a_brute_force_sklearn_search():
    rng = np.random.default_rng(0)
    y = rng.random(400) < 0.2
    s = rng.normal(0, 1, 400) + 1.5 * y
    cut, f1 = best_f1_cut(s, y, n_cuts=400)
    brute = max(f1_score(y, s > c) for c in np.unique(s))
    assert f1 == pytest.approx(brute, abs=1e-9)
    assert f1_score(y, s > cut) == pytest.approx(f1)


class _FakeDM:
    """A set-up datamodule stand-in: validation windows only."""

    def __init__(self, x: torch.Tensor, y: np.ndarray) -> None:
        self.ids = {"train": ["a"], "val": ["b"], "test": ["c"]}
        self._batches = [{"x": x[:50], "y": torch.tensor(y[:50], dtype=torch.float32)},
                         {"x": x[50:], "y": torch.tensor(y[50:], dtype=torch.float32)}]

    def val_dataloader(self):
        return self._batches


def test_tuning_uses_the_validation_windows_and_picks_the_best_grid_value():
    rng = np.random.default_rng(1)
    last = rng.uniform(100, 200, 120)
    y = (last > 150).astype(int)  # the label is exactly "the current |F| above 150 mN"
    x = torch.zeros((120, 4, 3))
    x[:, -1, 2] = torch.tensor(last, dtype=torch.float32)
    chosen = tune_on_validation({"level": "f1"}, {"threshold_mN": 160.0}, lambda kw: NETS.build("instant_threshold", **kw), _FakeDM(x, y))
    assert f1_score(y, last > chosen["level_mN"]) == 1.0
    assert 150.0 - 2.0 <= chosen["level_mN"] <= 150.0 + 0.1
    # a grid without a level: the level_mN giving the best F1 at the fixed decision (logit > 0) wins
    chosen = tune_on_validation({"grid": {"level_mN": [120.0, 150.0, 180.0]}}, {"threshold_mN": 160.0},
                                lambda kw: NETS.build("instant_threshold", **kw), _FakeDM(x, y))
    assert chosen["level_mN"] == 150.0


def _spec(eval_step: int = 1, horizon: int = 5) -> WarningTaskSpec:
    return WarningTaskSpec(sample_rate_hz=10.0, history=WindowSpec(history=1, stride=1), horizon=horizon, threshold_mN=160.0,
                           fraction=0.1, train_step=1, eval_step=eval_step)


def _table(mag: np.ndarray, score: np.ndarray) -> pd.DataFrame:
    n = len(mag)
    return pd.DataFrame({"recording_id": "r", "t": np.arange(n), "prob": (score > 0.5).astype(float), "score": score,
                         "y": (mag > 160).astype(int)})


def test_beta_uses_the_common_lookback_not_the_label_horizon_and_the_curve_agrees():
    mag = np.full(60, 100.0)
    mag[30:34] = 200.0
    score = np.zeros(60)
    score[22:26] = 0.9  # ends 4 samples before the onset: predicted within a 10-sample look-back, not within 3
    man = pd.DataFrame({"recording_id": ["r"], "user": ["U1"]})
    wide, narrow = EventScoring(lookback=10, merge_gap=2, reaction=2), EventScoring(lookback=3, merge_gap=2, reaction=2)
    a, _ = evaluate_predictions(_table(mag, score), {"r": mag}, _spec(horizon=5), wide, man)
    b, _ = evaluate_predictions(_table(mag, score), {"r": mag}, _spec(horizon=2), wide, man)
    assert a["beta"] == b["beta"] == 1.0  # the model's own horizon plays no part
    assert a["warning_time_median_s"] == pytest.approx(0.8)  # the run starts 8 samples before the onset
    c, _ = evaluate_predictions(_table(mag, score), {"r": mag}, _spec(), narrow, man)
    assert c["beta"] == 0.0
    curve = operating_curve(_table(mag, score), {"r": mag}, _spec(), wide, np.array([0.5, 0.95]))
    assert curve["beta"].tolist() == [1.0, 0.0]
    assert curve["false_alarms_per_min"].tolist() == [0.0, 0.0]


def test_cut_for_rate_picks_the_most_sensitive_cut_within_the_budget():
    curve = pd.DataFrame({"cut": [0.1, 0.3, 0.5, 0.7], "false_alarms_per_min": [9.0, 3.0, 2.0, 0.5]})
    assert cut_for_rate(curve, 2.0) == 0.5
    assert cut_for_rate(curve, 3.5) == 0.3
    assert cut_for_rate(curve, 0.1) == 0.7  # none within the budget: the least sensitive
    # below the cut with the most false alarms warnings merge into long runs: not an operating point
    merged = pd.DataFrame({"cut": [0.0, 0.1, 0.3, 0.5], "false_alarms_per_min": [0.2, 9.0, 3.0, 1.0]})
    assert cut_for_rate(merged, 2.0) == 0.5


def test_at_false_alarm_rate_interpolates_the_test_curve_by_hand():
    # a hand-built curve: the rising branch starts at cut 0.1 (9 / min); the merged cut 0.0 below it is ignored
    curve = pd.DataFrame({"cut": [0.0, 0.1, 0.3, 0.5, 0.6, 0.7], "false_alarms_per_min": [0.2, 9.0, 3.0, 1.0, 1.0, 0.5],
                          "beta": [1.0, 0.9, 0.7, 0.5, 0.3, 0.2], "beta_react": [1.0, 0.6, 0.4, 0.2, 0.1, 0.0],
                          "warning_time_median_s": [0.5, 0.4, 0.3, 0.2, 0.2, 0.1]})
    at = at_false_alarm_rate(curve, 2.0)
    # between 1.0 / min (cuts 0.5 and 0.6 averaged: beta 0.4, beta_react 0.15) and 3.0 / min (0.7, 0.4), halfway
    assert at["beta"] == pytest.approx((0.4 + 0.7) / 2) and at["beta_react"] == pytest.approx((0.15 + 0.4) / 2)
    assert at["warning_time_median_s"] == pytest.approx(0.25) and at["false_alarms_per_min"] == 2.0
    assert at_false_alarm_rate(curve, 9.0)["beta"] == pytest.approx(0.9)               # an end point itself
    assert np.isnan(at_false_alarm_rate(curve, 0.1)["beta"]) and np.isnan(at_false_alarm_rate(curve, 12.0)["beta_react"])


def test_alarms_per_min_counts_runs():
    w = np.zeros(1200, bool)  # one minute at 20 Hz
    w[10:20] = w[100:101] = w[500:700] = True
    assert alarms_per_min([w], 20.0) == pytest.approx(3.0)
    assert alarms_per_min([w, np.zeros(1200, bool)], 20.0) == pytest.approx(1.5)
    # chatter: runs closer than the merge gap are one alarm
    chatter = np.zeros(1200, bool)
    chatter[100:130:2] = True
    assert alarms_per_min([chatter], 20.0) == pytest.approx(15.0) and alarms_per_min([chatter], 20.0, merge_gap=2) == pytest.approx(1.0)
