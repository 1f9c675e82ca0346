"""The contact-depth feature x_c of the perforation front end: the fitted rest plane against a hand-built
film and a shifted simulated bench, the stream against the batch, the column selection of the SVM and
the GRU (the paper's six by default, x_c only where a config names it) and old six-column checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from datasets.perforation.frontend import FEATURES, PAPER_FEATURES, FrontEnd, FrontEndParams, FrontEndStream, feature_columns, fit_rest_plane
from datasets.perforation.generate import simulate_demonstration
from models.perforation.risk_classifier import RiskClassifierModule
from models.perforation.risk_svm import RiskSVM
from pipelines.families.perforation.adapter import model_columns


def test_rest_plane_of_a_hand_built_linear_film():
    rng = np.random.default_rng(0)
    depth = np.concatenate([np.linspace(-2.0, 4.0, 3000), np.linspace(4.0, -2.0, 3000)])   # a press and its withdrawal
    force = 0.08 + 0.15 * np.maximum(depth - 1.5, 0.0) + rng.normal(0, 0.06, len(depth))   # with a gauge bias of 0.08 N
    assert fit_rest_plane([(force, depth)]) == pytest.approx(1.5, abs=0.05)
    assert fit_rest_plane([(np.zeros(100), np.linspace(0, 1, 100))]) is None   # never in contact: nothing to fit


def test_rest_plane_follows_a_shifted_bench_and_x_c_is_depth_beyond_it():
    recs = [simulate_demonstration(s, 2) for s in (3, 4)]
    shift = 1.7   # the same bench with the depth measured from a zero 1.7 mm before the film
    # the pre-perforation parts, as the datamodule fits on (the tip slides through the hole afterwards)
    pairs = [(r["force"][: m["perforation_index"]], r["depth"][: m["perforation_index"]]) for r, m in recs]
    shifted = [(f, d + shift) for f, d in pairs]
    rest0, rest1 = fit_rest_plane(pairs), fit_rest_plane(shifted)
    # the simulated film rests at depth 0; its law is nearly linear below 0.3 N (k3 x^2 << k1)
    assert abs(rest0) < 0.5 and rest1 - rest0 == pytest.approx(shift, abs=1e-6)
    p = FrontEndParams(rest_plane_mm=rest1)
    f, d = shifted[0]
    feats = FrontEnd(p).features(f, d, smooth=False)
    np.testing.assert_allclose(feats[:, FEATURES.index("x_c")], np.maximum(d - rest1, 0.0))
    st = FrontEndStream(p)
    online = np.array([st.update(a, b) for a, b in zip(f[:500].tolist(), d[:500].tolist(), strict=True)])
    np.testing.assert_allclose(online, feats[:500], rtol=1e-8, atol=1e-8)


def test_models_use_the_paper_features_unless_a_config_names_x_c():
    assert feature_columns(None) == list(range(len(PAPER_FEATURES))) and FEATURES[: len(PAPER_FEATURES)] == PAPER_FEATURES
    assert model_columns(OmegaConf.create({"features": None})) == [0, 1, 2, 3, 4, 5]
    assert model_columns(OmegaConf.create({"features": ["f_hat", "x_c"]})) == [0, 6]
    with pytest.raises(KeyError, match="depth.*valid: f_hat"):
        model_columns(OmegaConf.create({"features": ["f_hat", "depth"]}))

    rng = np.random.default_rng(1)
    X = rng.normal(size=(300, len(FEATURES)))
    y = (X[:, 6] > 0.3).astype(int) + (X[:, 6] > 1.0)   # the level is read off x_c alone
    with_xc = RiskSVM(C=10.0, columns=[0, 6]).fit(X, y)
    paper = RiskSVM(C=10.0, columns=feature_columns(None)).fit(X, y)
    assert (with_xc.predict(X) == y).mean() > 0.95 > (paper.predict(X) == y).mean()

    net = RiskClassifierModule("risk_gru", {"hidden_size": 4, "fc_sizes": [4]}, n_features=2, columns=[0, 6]).eval()
    x = torch.randn(5, 3, len(FEATURES))
    with torch.no_grad():
        np.testing.assert_allclose(net(x).numpy(), net(x[..., [0, 6]]).numpy(), rtol=1e-6)
    with pytest.raises(ValueError, match="name 1 features, n_features is 2"):
        RiskClassifierModule("risk_gru", {}, n_features=2, columns=[0])


def test_a_six_column_svm_checkpoint_reads_the_first_six_columns(tmp_path):
    rng = np.random.default_rng(2)
    X6 = rng.normal(size=(200, 6))
    y = (X6[:, 0] > 0).astype(int) + (X6[:, 1] > 0.5)   # three levels, as the risk task
    old = RiskSVM(C=3.0).fit(X6, y)   # columns None: as saved before the front end computed x_c
    assert old.columns is None
    loaded = RiskSVM.load(old.save(tmp_path / "best.skops"))
    X7 = np.concatenate([X6, rng.normal(size=(200, 1))], axis=1)
    assert loaded.columns == [0, 1, 2, 3, 4, 5]
    np.testing.assert_array_equal(loaded.predict(X7), old.predict(X6))
    assert loaded.predict_one(X7[0]) == old.predict(X6[:1])[0]
