"""Perforation issue-10 pieces: the force-ratio rule (by hand, as a FoldEstimator on a fold), the
comparison table's margins against scipy, the level-1 share, the SVM grid chosen on validation
only, the film / subject populations (the exploratory pushes: tests/datasets/perforation/test_perforation_simulation.py)."""

from __future__ import annotations

import numpy as np
import pytest
from omegaconf import OmegaConf
from scipy import stats
from sklearn.metrics import balanced_accuracy_score

from datasets.perforation.datamodule import PerforationDataModule, RiskTaskSpec
from datasets.perforation.frontend import FrontEndParams, feature_columns
from datasets.perforation.generate import simulate_store
from datasets.perforation.physics import FilmParams, FilmPopulation
from datasets.perforation.simulator import SubjectPopulation
from datasets.store.reader import open_store
from models.perforation.force_ratio import ForceRatioRule
from models.perforation.risk_svm import RiskSVM
from pipelines.families.perforation.adapter import ForceRatioFoldEstimator, SVMFoldEstimator
from pipelines.families.perforation.exploration import study_populations
from pipelines.families.perforation.tables import comparison_frame, level1_share


def test_force_ratio_rule_by_hand(tmp_path):
    rule = ForceRatioRule(0.2, 0.4).fit([3.0, 4.0, 5.0])  # mean 4 N: thresholds 0.8 and 1.6 N
    assert rule.thresholds_N == pytest.approx((0.8, 1.6))
    f = np.array([0.0, 0.79, 0.8, 1.2, 1.599, 1.6, 9.0, -0.2])
    np.testing.assert_array_equal(rule.predict_force(f), [0, 0, 1, 1, 1, 2, 2, 0])
    back = ForceRatioRule.load(rule.save(tmp_path / "r.json"))
    assert back.f_p_ref == pytest.approx(4.0) and back.alpha_2 == 0.4
    with pytest.raises(RuntimeError):
        ForceRatioRule().predict_force(f)
    with pytest.raises(ValueError):
        ForceRatioRule().fit([])
    with pytest.raises(ValueError):
        ForceRatioRule(0.4, 0.2)


@pytest.fixture(scope="module")
def fold(tmp_path_factory):
    store = open_store(simulate_store(tmp_path_factory.mktemp("perf_rule") / "p.h5", 6, 2, seed=4, progress=False))
    ids = store.recording_ids
    spec = RiskTaskSpec(train_step=4, val_step=3)
    dm = PerforationDataModule(store, ids[:3], ids[3:5], ids[5:], spec, FrontEndParams())
    dm.setup()
    return store, dm


def test_force_ratio_estimator_uses_training_f_p_only(fold):
    store, dm = fold
    est = ForceRatioFoldEstimator(ForceRatioRule(0.2, 0.4))
    est.fit_fold(dm)
    f_p = store.manifest.set_index("recording_id")["f_p"]
    assert est.rule.f_p_ref == pytest.approx(float(f_p[dm.ids["train"]].mean()))  # not the val / test demonstrations'
    preds = est.predict_fold(dm)
    assert [p["online"] for p in preds] == [False, True]
    X, _, _, _ = dm.arrays("test")
    ref = f_p[dm.ids["train"]].mean()
    f_hat = X[:, 0]
    expected = (f_hat >= 0.2 * ref).astype(int) + (f_hat >= 0.4 * ref).astype(int)
    np.testing.assert_array_equal(preds[0]["pred"], expected)


def test_validation_samples_follow_val_step(fold):
    _, dm = fold
    _, y, _, t = dm.arrays("val")
    n = sum(len(np.arange(0, len(dm.recordings[r].levels), 3)) for r in dm.ids["val"])
    assert len(y) == n and t[1] - t[0] == 3
    assert len(dm.sets["val"]) == n


def test_svm_grid_is_chosen_on_validation(fold):
    _, dm = fold
    grid = {"C": [0.01, 10.0], "gamma": ["scale"]}
    est = SVMFoldEstimator(RiskSVM(), grid)
    est.fit_fold(dm)
    X, y, _, _ = dm.arrays("train")
    Xv, yv, _, _ = dm.arrays("val")
    assert est.svm.columns == feature_columns(None)   # no feature subset given: the paper's six
    scores = [balanced_accuracy_score(yv, RiskSVM(C=C, columns=est.svm.columns).fit(X, y).predict(Xv)) for C in grid["C"]]
    assert [s["val_balanced_accuracy"] for s in est.svm.meta["grid"]] == pytest.approx(scores)
    assert est.svm.C == grid["C"][int(np.argmax(scores))]
    no_val = PerforationDataModule(dm.store, dm.ids["train"], [], dm.ids["test"], dm.spec, FrontEndParams())
    no_val.setup()
    with pytest.raises(ValueError, match="validation"):
        SVMFoldEstimator(RiskSVM(), grid).fit_fold(no_val)
    with pytest.raises(KeyError):
        SVMFoldEstimator(RiskSVM(), {"kernel": ["rbf"]})


def _folds(ba: list[float], l1: list[float], n1: float = 10.0) -> list[tuple[str, dict[str, float]]]:
    return [(f"fold{i}", {"balanced_accuracy": b, "acc_level1": a, "acc_level0": 1.0, "acc_level2": 1.0, "macro_f1": b,
                          "online.balanced_accuracy": b - 0.1, "online.acc_level1": a - 0.1,
                          "n_level0": 970.0, "n_level1": n1, "n_level2": 20.0}) for i, (b, a) in enumerate(zip(ba, l1, strict=True))]


def test_comparison_margins_against_scipy():
    svm = _folds([0.80, 0.70, 0.90, 0.75], [0.5, 0.4, 0.6, 0.3])
    online = _folds([0.72, 0.69, 0.85, 0.70], [0.4, 0.4, 0.5, 0.3])
    rule = _folds([0.78, 0.72, 0.80, 0.74], [0.6, 0.5, 0.5, 0.4])
    df, note = comparison_frame([("svm", "svm_rbf", "smoother", svm), ("online", "svm_rbf", "filter", online),
                                 ("rule", "force_ratio", "smoother", rule)], "rule", paper_level1_share=0.0045)
    d = 100 * (np.array([0.80, 0.70, 0.90, 0.75]) - np.array([0.78, 0.72, 0.80, 0.74]))
    p = stats.ttest_rel([0.80, 0.70, 0.90, 0.75], [0.78, 0.72, 0.80, 0.74]).pvalue
    col = "margin bal. acc. vs rule (pp)"
    assert df.loc[0, col] == f"{d.mean():+.1f} ± {d.std(ddof=1):.1f} (paired t, p = {p:.3g}, n = 4)"
    # a filter-trained model is compared with the rule's forward-filter metrics (rule online = rule - 0.1)
    d_on = 100 * (np.array([0.72, 0.69, 0.85, 0.70]) - (np.array([0.78, 0.72, 0.80, 0.74]) - 0.1))
    assert df.loc[1, col].startswith(f"{d_on.mean():+.1f} ± {d_on.std(ddof=1):.1f}")
    assert df.loc[2, col] == "-"
    assert list(df["best"]) == ["**best**", "", ""]
    assert "1.00 %" in note and "0.45 %" in note
    # when the rule has the best balanced accuracy, the footnote says so
    df2, note2 = comparison_frame([("svm", "svm_rbf", "smoother", _folds([0.6] * 4, [0.3] * 4)), ("rule", "force_ratio", "smoother", rule)], "rule")
    assert list(df2["best"]) == ["", "**best**"] and "no classifier beats the force-ratio rule" in note2


def test_level1_share_by_hand():
    assert level1_share([{"n_level0": 90.0, "n_level1": 5.0, "n_level2": 5.0}, {"n_level0": 95.0, "n_level1": 0.0, "n_level2": 5.0}]) == 0.025
    assert np.isnan(level1_share([]))


def test_film_population_spreads_f_p_and_scales_with_thickness():
    rng = np.random.default_rng(0)
    films = [FilmPopulation().draw(rng) for _ in range(2000)]
    f_p = np.array([f.static_force(f.x_perforation_mm) for f in films])
    assert 0.25 < f_p.std() / f_p.mean() < 0.5  # the documented ~35 %, against 8.5 % before
    assert 3.0 < np.median(f_p) < 3.8
    thin = FilmPopulation(stiffness_log_sd=0.0, thickness_sd_um=0.0).draw(np.random.default_rng(1))
    assert thin.stiffness_scale == pytest.approx(1.0) and thin.thickness_um == 8.0
    p = FilmParams(stiffness_scale=1.3)
    assert p.static_force(p.depth_at_force(2.0)) == pytest.approx(2.0, rel=1e-9)


def test_subject_population_and_study_film_batch():
    sp = SubjectPopulation()
    a, b = sp.draw("S1", np.random.default_rng(3)), sp.draw("S1", np.random.default_rng(3))
    assert a == b
    ceilings = np.array([sp.draw("S", np.random.default_rng(i)).max_press_N for i in range(3000)])
    assert np.median(ceilings) == pytest.approx(1.5, rel=0.05)
    assert np.std(np.log(ceilings)) == pytest.approx(0.35, rel=0.1)
    cfg = OmegaConf.create({"dataset": {"simulate": {"film": {"stiffness_log_sd": 0.25, "x_perforation_sd_mm": 0.6}}},
                            "exploration": {"film_batch": {"stiffness_log_mean": 0.1}, "subject_population": {"max_press_median_N": 2.0,
                                                                                                              "speed_mm_s": [4.0, 5.0]}}})
    films, subjects = study_populations(cfg)
    assert films.stiffness_log_mean == 0.1 and films.stiffness_log_sd == 0.25 and films.x_perforation_sd_mm == 0.6
    assert subjects.max_press_median_N == 2.0 and subjects.speed_mm_s == (4.0, 5.0)
    films2, _ = study_populations(OmegaConf.create({"dataset": {"simulate": {"film": {}}}, "exploration": {"film_batch": {}}}))
    assert films2 == FilmPopulation()


def test_svm_feature_subset_against_sklearn(fold):
    _, dm = fold
    X, y, _, _ = dm.arrays("train")
    Xt, _, _, _ = dm.arrays("test")
    svm = RiskSVM(C=10.0, columns=[0, 1]).fit(X, y)
    from sklearn.preprocessing import StandardScaler
    from sklearn.svm import SVC

    scaler = StandardScaler().fit(X[:, :2])
    ref = SVC(C=10.0, gamma="scale", class_weight={c: [1.0, 1.2, 2.0][int(c)] for c in np.unique(y)}).fit(scaler.transform(X[:, :2]), y)
    np.testing.assert_array_equal(svm.predict(Xt), ref.predict(scaler.transform(Xt[:, :2])))
    assert all(svm.predict_one(x) == p for x, p in zip(Xt[:200], svm.predict(Xt[:200]), strict=True))
    del svm.columns  # a model saved before feature subsets existed uses every column
    assert svm._select(Xt).shape == Xt.shape


def test_rule_online_detector_gives_the_offline_rule_levels(fold, tmp_path):
    """The force-ratio rule in the loop (Table II's baseline row): loaded from its fold checkpoint, one
    sample in, one level out, equal to the rule on the forward-filter features of the offline pipeline."""
    from pipelines.families.perforation.exploration import ExplorationStudy, run_exploration, table2
    from pipelines.families.perforation.online_detector import OnlineRiskDetector

    store, dm = fold
    est = ForceRatioFoldEstimator(ForceRatioRule(0.2, 0.4))
    est.fit_fold(dm)
    det = OnlineRiskDetector.from_checkpoint(est.save(tmp_path / "best.json"))
    assert det.front_end.params == dm.front_end
    rid = dm.ids["test"][0]
    n = len(dm.recordings[rid].levels)
    force, depth = store.read(rid, "force")[:n], store.read(rid, "depth")[:n]
    online = np.array([det.update(f, x) for f, x in zip(force.tolist(), depth.tolist(), strict=True)])
    X, _, rec, _ = dm.arrays("test", online=True)
    np.testing.assert_array_equal(online, est.rule.predict_force(X[rec == 0, 0]))
    study = ExplorationStudy(det, ["S1"], 2, seed=1, baseline=det)
    assert tuple(study.conditions) == ("conventional", "detector", "rule")
    assert tuple(ExplorationStudy(det, ["S1"], 2, seed=1).conditions) == ("conventional", "detector")
    frame, _ = run_exploration(det, ["S1"], 2, seed=1)
    assert list(table2(frame)["System"]) == ["Conventional force feedback system", "The proposed system"]


@pytest.fixture(scope="module")
def two_test_fold(tmp_path_factory):
    store = open_store(simulate_store(tmp_path_factory.mktemp("perf_oracle") / "p.h5", 6, 2, seed=5, progress=False, n_event_free=1))
    ids = store.recording_ids
    dm = PerforationDataModule(store, ids[:3], ids[3:4], ids[4:], RiskTaskSpec(train_step=4, val_step=3), FrontEndParams())
    dm.setup()
    return store, dm


def _expected_levels(dm, refs):
    X, _, rec, _ = dm.arrays("test", include_event_free=True)
    ref = np.asarray(refs)[rec]
    return (X[:, 0] >= 0.2 * ref).astype(int) + (X[:, 0] >= 0.4 * ref).astype(int)


def test_f_p_oracle_scales_each_test_film_by_its_own_tear_force(two_test_fold):
    store, dm = two_test_fold
    man = store.manifest.set_index("recording_id")
    test = dm.ids["test"]
    assert len(dm.perforated_ids("test")) == 2 and len(dm.event_free_ids("test")) == 1
    est = ForceRatioFoldEstimator(ForceRatioRule(0.2, 0.4, oracle="f_p"))
    est.fit_fold(dm)
    own = []
    for rid in test:
        if dm.recordings[rid].perforated:
            own.append(float(man.loc[rid, "f_p"]))
        else:   # the event-free film: its static force at its tear deflection (hand-computed)
            s, x = float(man.loc[rid, "stiffness_scale"]), float(man.loc[rid, "x_perforation_mm"])
            own.append(s * (FilmParams().k1_N_per_mm * x + FilmParams().k3_N_per_mm3 * x**3))
    pred = est.predict_fold(dm)[0]["pred"]
    np.testing.assert_array_equal(pred, _expected_levels(dm, own))
    # a planted mismatch (the two perforated test films' f_p swapped) gives other levels: the test can fail
    swapped = [own[1], own[0], *own[2:]]
    assert not np.array_equal(pred, _expected_levels(dm, swapped))
    # and the oracle reads only the test recording's own manifest row
    real_row = dm.manifest_row
    dm.manifest_row = lambda rid: real_row(test[1] if rid == test[0] else rid)
    try:
        mixed = ForceRatioFoldEstimator(ForceRatioRule(0.2, 0.4, oracle="stiffness"))
        mixed.fit_fold(dm)
        assert not np.array_equal(mixed.predict_fold(dm)[0]["pred"],
                                  _expected_levels(dm, [mixed.rule.reference_for(stiffness_scale=float(man.loc[r, "stiffness_scale"])) for r in test]))
    finally:
        dm.manifest_row = real_row


def test_stiffness_oracle_is_the_log_log_fit_of_the_training_films(two_test_fold, tmp_path):
    store, dm = two_test_fold
    man = store.manifest.set_index("recording_id")
    est = ForceRatioFoldEstimator(ForceRatioRule(0.2, 0.4, oracle="stiffness"))
    est.fit_fold(dm)
    train = dm.perforated_ids("train")
    b, a = np.polyfit(np.log(man.loc[train, "stiffness_scale"].astype(float)), np.log(man.loc[train, "f_p"].astype(float)), 1)
    refs = [np.exp(a + b * np.log(float(man.loc[r, "stiffness_scale"]))) for r in dm.ids["test"]]
    np.testing.assert_array_equal(est.predict_fold(dm)[0]["pred"], _expected_levels(dm, refs))
    back = ForceRatioRule.load(est.rule.save(tmp_path / "oracle.json"))
    assert back.oracle == "stiffness" and back.log_fit == pytest.approx((a, b))
    with pytest.raises(ValueError, match="oracle"):
        ForceRatioRule(oracle="nonesuch")


def test_oracle_rows_are_labelled_never_best_and_give_the_headroom():
    rule = _folds([0.70, 0.72, 0.74, 0.71], [0.5] * 4)
    gru = _folds([0.71, 0.70, 0.76, 0.72], [0.5] * 4)
    oracle = _folds([0.80, 0.79, 0.85, 0.81], [0.7] * 4)
    df, note = comparison_frame([("gru", "gru", "smoother", gru), ("rule", "force_ratio", "smoother", rule),
                                 ("oracle", "force_ratio_oracle_fp", "smoother", oracle)], "rule", oracles=["oracle"])
    row = df.set_index("experiment").loc["oracle"]
    assert row["model"].endswith("oracle (not deployable)") and row["best"] == ""
    assert df.set_index("experiment").loc["gru", "best"] == "**best**"
    d = 100 * (np.array([0.80, 0.79, 0.85, 0.81]) - np.array([0.70, 0.72, 0.74, 0.71]))
    assert "Headroom of the ceiling oracle over the baseline" in note and f"pp): {d.mean():+.1f} ± {d.std(ddof=1):.1f} (paired t" in note
