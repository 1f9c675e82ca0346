"""The suture family's networks and baselines: the light Inception-ResNet-v2's parameter count
against the paper's 22,294,560, the temporal head's layer sizes by hand, the ridge on position
against scikit-learn with alpha chosen on validation, and Tables 1 / 2 on hand-made fold metrics."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.linear_model import Ridge

from models.suture.baselines import SutureBaseline, position_features
from models.suture.inception_resnet import PAPER_PARAMETERS, LightInceptionResNetV2, parameter_count
from models.suture.networks import SmallCNN, TemporalHead
from pipelines.families.suture.tables import table1, table2


def test_parameter_count_against_the_paper():
    # the paper's 22,294,560 is exactly the encoder (without the force FC) with the original
    # stem / reduction filters and 3 A + 5 B + 3 C blocks
    full = LightInceptionResNetV2(stem_scale=1.0)
    assert parameter_count(full) - parameter_count(full.fc) == PAPER_PARAMETERS == 22_294_560
    # the text's "half filters" in the stem and the reductions: the blocks run at residual widths 160 / 544 / 1040
    half = LightInceptionResNetV2()
    assert half.widths == {"A": 160, "B": 544, "C": 1040}
    assert parameter_count(half) - parameter_count(half.fc) == 10_834_720
    assert half.feature_dim == 1536


@pytest.mark.slow
def test_encoder_at_the_papers_input_size_gives_1536_features():
    net = LightInceptionResNetV2().eval()
    with torch.inference_mode():
        assert net.features(torch.zeros(1, 3, 240, 320)).shape == (1, 1536)
    small = LightInceptionResNetV2(width=0.25, padding="same").eval()
    with torch.inference_mode():
        assert small.features(torch.zeros(2, 3, 48, 64)).shape == (2, 384) and small(torch.zeros(2, 3, 48, 64)).shape == (2,)
    with pytest.raises(ValueError, match="padding"):
        LightInceptionResNetV2(padding="reflect")


def _lstm_params(i: int, h: int) -> int:
    return 4 * (i * h + h * h + 2 * h)


def test_temporal_head_sizes_by_hand():
    d = 1536 + 3
    head = TemporalHead(d)
    fc = (d * 1056 + 1056) + (1056 * 512 + 512) + (512 * 128 + 128)
    assert parameter_count(head) == fc + _lstm_params(128, 32) + _lstm_params(32, 16) + 17
    assert head(torch.zeros(4, 32, d)).shape == (4,)
    flat = TemporalHead(d, lstm=())
    assert parameter_count(flat) == fc + 129 and flat(torch.zeros(4, 1, d)).shape == (4,)
    assert SmallCNN()(torch.zeros(3, 3, 48, 64)).shape == (3,)


class _DM:
    def __init__(self, splits):
        self.splits = splits
        self.ids = {k: ["r"] if v is not None else [] for k, v in splits.items()}

    def arrays(self, split):
        return self.splits[split]


def _split(rng, n_seq=6, n=30):
    pos, y, rec, step = [], [], [], []
    for s in range(n_seq):
        p = 0.3 + np.cumsum(rng.normal(0, 0.01, (n, 3)), 0)
        pos.append(p), y.append(3 * (p[:, 0] - p[0, 0]) + rng.normal(0, 0.05, n)), rec.append(np.full(n, s)), step.append(np.arange(n))
    return {"pos": np.concatenate(pos), "y": np.concatenate(y), "rec": np.concatenate(rec), "step": np.concatenate(step)}


def test_position_features_by_hand():
    pos = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [5, 5, 5], [6, 5, 5]], float)
    f = position_features(pos, np.array([0, 0, 0, 1, 1]), np.array([0, 1, 2, 0, 1]), (1,))
    np.testing.assert_array_equal(f[2, :3], [3, 0, 0])
    np.testing.assert_array_equal(f[2, 3:6], [1, 0, 0])            # one frame earlier
    np.testing.assert_array_equal(f[3, 3:6], [5, 5, 5])            # a sequence's first frame has no earlier one
    np.testing.assert_array_equal(f[4, 6:9], [1, 0, 0])            # travel from the sequence's first frame
    assert f[2, 9] == pytest.approx(3.0)


def test_ridge_on_position_matches_sklearn_and_tunes_alpha_on_validation():
    rng = np.random.default_rng(0)
    tr, va, te = _split(rng), _split(rng), _split(rng)
    b = SutureBaseline("ridge_position", alphas=(1e-3, 1.0, 1e3))
    b.fit_fold(_DM({"train": tr, "val": va, "test": te}))
    X = position_features(tr["pos"], tr["rec"], tr["step"], b.lags)
    mu, sd = X.mean(0), X.std(0)
    mse = {}
    for a in (1e-3, 1.0, 1e3):
        ref = Ridge(alpha=a).fit((X - mu) / sd, tr["y"])
        Xv = (position_features(va["pos"], va["rec"], va["step"], b.lags) - mu) / sd
        mse[a] = np.mean((ref.predict(Xv) - va["y"]) ** 2)
    assert b.state["alpha"] == min(mse, key=mse.get)
    ref = Ridge(alpha=b.state["alpha"]).fit((X - mu) / sd, tr["y"])
    Xt = (position_features(te["pos"], te["rec"], te["step"], b.lags) - mu) / sd
    np.testing.assert_allclose(b.predict_fold(_DM({"train": tr, "val": va, "test": te}))[0]["pred"], ref.predict(Xt), rtol=1e-4, atol=1e-5)
    mean = SutureBaseline("mean")
    mean.fit_fold(_DM({"train": tr, "val": va, "test": te}))
    assert mean.predict_arrays(te)[0] == pytest.approx(tr["y"].mean())
    with pytest.raises(KeyError, match="valid"):
        SutureBaseline("median")


def test_baseline_save_load_roundtrip(tmp_path):
    rng = np.random.default_rng(1)
    dm = _DM({"train": _split(rng), "val": _split(rng), "test": _split(rng)})
    b = SutureBaseline("ridge_position")
    b.fit_fold(dm)
    c = SutureBaseline.load(b.save(tmp_path / "b.pkl"))
    np.testing.assert_array_equal(b.predict_fold(dm)[0]["pred"], c.predict_fold(dm)[0]["pred"])


def _fold_metrics():
    views = {90: (0.10, 0.30, 0.50), 65: (0.06, 0.20, 0.40), 55: (0.07, 0.22, 0.45), 30: (0.12, 0.40, 0.55)}
    m = {}
    for meth, j in (("proposed", 0), ("ridge_position", 1), ("mean", 2)):
        for v, vals in views.items():
            m[f"rmse_{meth}.v{v}"], m[f"maxae_{meth}.v{v}"] = vals[j], 3 * vals[j]
        m[f"rmse_{meth}"], m[f"maxae_{meth}"] = float(np.mean([x[j] for x in views.values()])), 1.5
        for skin in ("Skin1", "Skin2"):
            for c in (1, 2):
                m[f"rmse_{meth}.{skin}.c{c}"], m[f"maxae_{meth}.{skin}.c{c}"] = 0.1 * (j + 1), 0.5
        m[f"val/rmse_{meth}"] = 0.1 * (j + 1)              # selection: on the validation sequences
    return m


def test_table2_marks_the_best_row_and_the_margin_over_the_strongest_baseline():
    df, verdict = table2([_fold_metrics()], [90, 65, 55, 30])
    rows = df[df[""] == "RMSE"].set_index("Model")
    assert rows.loc["Proposed network", "best"] == "◀ best"
    col = "margin over ridge_position (RMSE)"
    diffs = np.array([0.30 - 0.10, 0.20 - 0.06, 0.22 - 0.07, 0.40 - 0.12])
    assert rows.loc["Proposed network", col].startswith(f"{diffs.mean():+.4f} N ± {diffs.std(ddof=1):.4f}")
    assert "n = 4" in rows.loc["Proposed network", col] and "beats the strongest baseline" in verdict
    worse = _fold_metrics()
    for k in list(worse):
        if k.startswith(("rmse_proposed", "val/rmse_proposed")):
            worse[k] = 1.0
    _, verdict = table2([worse], [90, 65, 55, 30])
    assert "A trivial baseline wins" in verdict and "chosen on the validation RMSE" in verdict


def test_table1_has_the_skin_condition_cells_and_the_baseline():
    df, note = table1([_fold_metrics()])
    assert list(df["Soft object"]) == ["Skin1", "Skin1", "Skin2", "Skin2", "All test dataset"]
    assert "ridge_position" in note and df.iloc[0]["margin (N, + = proposed better)"] == "+0.1000"


def test_table2_verdict_follows_the_sign_of_the_margin():
    """Chosen best on validation but worse than the baseline on the test views: the verdict says so."""
    m = _fold_metrics()
    for v in (90, 65, 55, 30):
        m[f"rmse_proposed.v{v}"] = m[f"rmse_ridge_position.v{v}"] + 0.1
    _, verdict = table2([m], [90, 65, 55, 30])
    assert "loses to the strongest baseline" in verdict and "margin -0.1000 N" in verdict
    # a positive mean margin within the spread over the views is a tie, not a win
    for k, v in zip((90, 65, 55, 30), (-0.2, 0.3, -0.25, 0.2), strict=True):
        m[f"rmse_proposed.v{k}"] = m[f"rmse_ridge_position.v{k}"] + v
    _, verdict = table2([m], [90, 65, 55, 30])
    assert "ties (no significant difference with) the strongest baseline" in verdict
