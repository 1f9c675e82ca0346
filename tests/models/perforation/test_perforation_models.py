"""Perforation models: compiled SVM decision against scikit-learn, per-class metrics against
scikit-learn, the online detector against the offline pipeline, the safety controller's mapping,
the GRU classifier, the exploration study."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.metrics import balanced_accuracy_score, confusion_matrix, f1_score, recall_score
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from datasets.perforation.datamodule import PerforationDataModule, RiskTaskSpec
from datasets.perforation.frontend import FrontEndParams
from datasets.perforation.generate import simulate_store
from datasets.store.reader import open_store
from models.compiled_svm import CompiledRBFDecision
from models.perforation.risk_classifier import RiskClassifierModule
from models.perforation.risk_svm import RiskSVM
from pipelines.families.perforation.adapter import SVMFoldEstimator
from pipelines.families.perforation.online_detector import OnlineRiskDetector
from pipelines.families.perforation.safety_controller import LEVEL_ACTIONS, SafetyController
from pipelines.metrics.classification import confusion, per_class_metrics


def test_compiled_decision_reproduces_sklearn():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(1500, 6)) * np.array([1, 10, 0.1, 5, 1, 1])
    y = (X[:, 0] > 0).astype(int) + (X[:, 0] + 0.1 * X[:, 1] > 1).astype(int)
    scaler = StandardScaler().fit(X)
    svc = SVC(C=3.0, gamma=0.3, class_weight={0: 1, 1: 1.2, 2: 2}, decision_function_shape="ovo").fit(scaler.transform(X), y)
    comp = CompiledRBFDecision.from_svc(svc, scaler.mean_, scaler.scale_)
    Xt = rng.normal(size=(3000, 6)) * np.array([1, 10, 0.1, 5, 1, 1])
    ref = svc.predict(scaler.transform(Xt))
    np.testing.assert_allclose(comp.decision(Xt), svc.decision_function(scaler.transform(Xt)), atol=1e-9)
    np.testing.assert_array_equal(comp.predict(Xt), ref)
    assert all(comp.predict_one(x) == r for x, r in zip(Xt[:300], ref[:300], strict=True))


def test_per_class_metrics_against_sklearn():
    rng = np.random.default_rng(1)
    y = rng.integers(0, 3, 500)
    p = np.where(rng.random(500) < 0.7, y, rng.integers(0, 3, 500))
    m = per_class_metrics(y, p, 3)
    np.testing.assert_allclose([m[f"acc_level{c}"] for c in range(3)], recall_score(y, p, average=None))
    np.testing.assert_array_equal(confusion(y, p, 3), confusion_matrix(y, p, labels=[0, 1, 2]))
    assert m["balanced_accuracy"] == pytest.approx(balanced_accuracy_score(y, p))
    assert m["macro_f1"] == pytest.approx(f1_score(y, p, average="macro"))
    assert m["correct_level1"] == ((y == 1) & (p == 1)).sum() and m["n_level2"] == (y == 2).sum()
    # a class absent from the test set: its accuracy is undefined, not 0
    m2 = per_class_metrics(np.array([0, 0, 2]), np.array([0, 1, 2]), 3)
    assert np.isnan(m2["acc_level1"]) and m2["balanced_accuracy"] == pytest.approx(0.75)


@pytest.fixture(scope="module")
def fold(tmp_path_factory):
    store = open_store(simulate_store(tmp_path_factory.mktemp("perf") / "p.h5", 4, 2, seed=2, progress=False))
    ids = store.recording_ids
    dm = PerforationDataModule(store, ids[:3], [], ids[3:], RiskTaskSpec(train_step=4), FrontEndParams(), train_features="filter")
    dm.setup()
    svm = RiskSVM(C=10.0)
    SVMFoldEstimator(svm).fit_fold(dm)
    return store, dm, svm


def test_online_detector_gives_the_offline_levels(fold):
    """One sample in, one level out: the same levels as the offline pipeline with the forward filter."""
    store, dm, svm = fold
    rid = dm.ids["test"][0]
    det = OnlineRiskDetector(dm.front_end, svm)
    force, depth = store.read(rid, "force"), store.read(rid, "depth")
    n = len(dm.recordings[rid].levels)
    online = np.array([det.update(f, x) for f, x in zip(force[:n].tolist(), depth[:n].tolist(), strict=True)])
    X, _, rec, t = dm.arrays("test", online=True)
    np.testing.assert_array_equal(online, svm.predict(X[rec == 0]))
    assert len(set(online)) == 3


def test_estimator_save_load_roundtrip(fold, tmp_path):
    _, dm, svm = fold
    path = svm.save(tmp_path / "best.skops")
    back = RiskSVM.load(path)
    X, _, _, _ = dm.arrays("test")
    np.testing.assert_array_equal(back.predict(X), svm.predict(X))
    assert back.meta["front_end"]["k_bar"] == dm.front_end.k_bar
    det = OnlineRiskDetector.from_checkpoint(path)
    assert det.front_end.params == dm.front_end


class FixedLevels:
    def __init__(self, levels):
        self.levels = list(levels)

    def reset(self):
        pass

    def update(self, force, depth):
        return self.levels.pop(0)


def test_safety_controller_mapping_and_latch():
    assert LEVEL_ACTIONS == {0: (True, False), 1: (True, True), 2: (False, False)}
    c = SafetyController(FixedLevels([0, 1, 2, 0, 0, 0, 0]), latch_withdraw_mm=1.0)
    assert c.gate(0.0) == 0.0
    c.update(0, 0)
    assert (c.motion_on, c.feedback_on) == (True, False) and c.gate(1.0) == 1.0
    c.update(0, 0)  # level 1: motion on, feedback on
    assert (c.motion_on, c.feedback_on) == (True, True) and c.gate(2.0) == 2.0
    c.update(0, 0)  # level 2: the slave holds at 2.0 however far the master goes
    assert (c.motion_on, c.feedback_on) == (False, False) and c.gate(3.0) == 2.0
    c.update(0, 0)  # level 0 again, but latched: still held
    assert c.gate(3.5) == 2.0 and not c.motion_on
    assert c.gate(1.5) == 1.5  # withdrawal always passes
    c.update(0, 0)
    assert c.gate(0.9) == 0.9 and not c.latched  # withdrawn 1.1 mm behind the hold point: released
    c.update(0, 0)
    assert c.gate(1.2) == 1.2
    # without the latch the stop lasts only while level 2 is reported
    c2 = SafetyController(FixedLevels([2, 0]), latch_withdraw_mm=None)
    c2.gate(1.0)
    c2.update(0, 0)
    assert c2.gate(2.0) == 1.0
    c2.update(0, 0)
    assert c2.gate(2.0) == 2.0


def test_gru_classifier_shapes_and_class_weights(fold):
    _, dm, _ = fold
    module = RiskClassifierModule("risk_gru", {"hidden_size": 8, "fc_sizes": [8]}, 6, class_weight=[1.0, 1.2, 2.0])
    x = torch.randn(5, 20, 6)
    assert module(x).shape == (5, 3)
    out = module.predict_step({"x": x, "y": torch.zeros(5), "rec": torch.zeros(5, dtype=torch.long), "t": torch.arange(5)}, 0)
    assert out["pred"].shape == (5,) and torch.allclose(out["prob"].sum(-1), torch.ones(5))
    logits = torch.tensor([[2.0, 0.0, 0.0]])
    w = torch.nn.functional.cross_entropy(logits, torch.tensor([2]), weight=torch.tensor([1.0, 1.2, 2.0]))
    assert module._loss(logits, torch.tensor([2.0])) == pytest.approx(float(w))


def test_exploration_detector_prevents_perforations(fold):
    from pipelines.families.perforation.exploration import run_exploration, table2

    _, dm, svm = fold
    det = OnlineRiskDetector(dm.front_end, svm)
    frame, sessions = run_exploration(det, ["S2", "S4"], 8, seed=200)
    conv, prop = frame[frame.system == "conventional"], frame[frame.system == "detector"]
    assert conv["perforated"].sum() > prop["perforated"].sum()
    assert (prop["peak_over_f_p"].to_numpy() < conv["peak_over_f_p"].to_numpy()).all()
    assert (sessions[("detector", "S2")][0].levels == 2).any()
    t2 = table2(frame)
    assert list(t2["Number of perforation"]) == [f"{int(conv['perforated'].sum())}/2", f"{int(prop['perforated'].sum())}/2"]
