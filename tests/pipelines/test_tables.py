"""Aggregation and table rendering."""

import numpy as np
import pandas as pd
import pytest

from pipelines.tables import aggregate, mean_sd, write_table


def test_aggregate_mean_and_sample_sd():
    agg = aggregate([{"beta": 0.9, "f1": 0.5}, {"beta": 1.0, "f1": float("nan")}, {"beta": 0.8}])
    assert agg["beta.mean"] == pytest.approx(0.9)
    assert agg["beta.sd"] == pytest.approx(np.std([0.9, 1.0, 0.8], ddof=1))
    assert agg["f1.mean"] == 0.5 and "f1.sd" not in agg  # one finite value: no SD


def test_mean_sd_format():
    assert mean_sd(0.91234, 0.0312) == "0.912 ± 0.031"
    assert mean_sd(0.5, None) == "0.500"
    assert mean_sd(float("nan"), 0.1) == "-"


def test_write_table_files(tmp_path):
    df = pd.DataFrame({"user": ["U1", "U2"], "C0": [3.1, 2.4]})
    paths = write_table(df, tmp_path / "t1", title="Table I", footnote="alpha in %")
    assert [p.suffix for p in paths] == [".md", ".csv", ".tex"]
    md = paths[0].read_text()
    assert md.startswith("### Table I") and "| U1" in md and "alpha in %" in md
    assert pd.read_csv(paths[1]).equals(df)
    assert "\\begin{tabular}" in paths[2].read_text()


def test_paired_margin_against_scipy_and_by_hand():
    from scipy import stats

    from pipelines.statistics import best_row, paired_margin

    model = {"fold0": 0.90, "fold1": 0.80, "fold2": 0.85, "fold3": 0.70}
    base = {"fold0": 0.80, "fold1": 0.78, "fold2": 0.75, "fold4": 0.99}  # fold3 / fold4 unpaired: dropped
    m = paired_margin(model, base)
    d = np.array([0.10, 0.02, 0.10])
    assert m.n == 3 and m.diff == pytest.approx(d.mean()) and m.sd == pytest.approx(d.std(ddof=1))
    assert m.p == pytest.approx(stats.ttest_rel([0.90, 0.80, 0.85], [0.80, 0.78, 0.75]).pvalue)
    # lower is better (RMSE): the sign flips so a positive margin still means "the model is better"
    assert paired_margin({"a": 1.0, "b": 2.0}, {"a": 1.5, "b": 2.1}, higher_is_better=False).diff == pytest.approx(0.3)
    assert paired_margin({"a": 1.0}, {"a": 0.5}).describe() == "+0.500 (paired t, n = 1)"
    assert paired_margin({}, {"a": 0.5}).describe() == "-"
    assert m.describe(2).startswith("+0.07 ± 0.05 (paired t, p = ")
    assert best_row({"x": 1.0, "y": float("nan"), "z": 3.0}) == "z" and best_row({"x": 1.0, "z": 3.0}, higher_is_better=False) == "x"
    assert best_row({"x": float("nan")}) is None


@pytest.mark.slow
def test_tables_read_the_recipe_run_not_a_sweep_job(tmp_path):
    """A sweep job or Optuna trial of an experiment (run key <name>/<overrides>) finishing after the
    recipe's own run never replaces it in the tables."""
    from pipelines.tracking import Tracker, latest_parent_runs

    tracker = Tracker(f"sqlite:///{tmp_path}/mlflow.db", "tables-test")
    own, _ = tracker.parent_run("exp_a", "h1", {"surgforce.experiment": "exp_a", "surgforce.run_key": "exp_a"})
    tracker.complete(own)
    job, _ = tracker.parent_run("exp_a/model.lr=0.1", "h2", {"surgforce.experiment": "exp_a", "surgforce.run_key": "exp_a/model.lr=0.1"})
    tracker.complete(job)
    legacy, _ = tracker.parent_run("exp_b", "h3", {"surgforce.experiment": "exp_b"})   # a run from before run keys
    tracker.complete(legacy)
    latest = latest_parent_runs(tracker, None)
    assert {k: r.info.run_id for k, r in latest.items()} == {"exp_a": own, "exp_b": legacy}


def test_a_split_experiments_parts_join_fold_by_fold():
    """report_joined: the parts of one experiment trained side by side (other stages, the same folds)
    give the host's folds their metrics; a part that lacks a fold or reports a host's metric is refused;
    a part is not reported alone; an absent part leaves the host as it is."""
    from types import SimpleNamespace

    from omegaconf import OmegaConf

    from pipelines.tracking import ExperimentRuns, joined_experiments, joined_fold_metrics, results_table

    def run(name, tags, metrics):
        return SimpleNamespace(data=SimpleNamespace(tags=tags, metrics=dict(metrics)),
                               info=SimpleNamespace(run_name=name, run_id=f"id-{name}", artifact_uri=f"file:///a/{name}"))

    def exp(name, folds):
        return ExperimentRuns(name, run(name, {}, {"rmse.mean": 1.0}), [run(f"{name}-{f}", {"surgforce.fold": f}, m) for f, m in folds.items()])

    def joined_of(*experiments):
        tidy = results_table(None, list(experiments))
        return joined_fold_metrics(tidy, experiments[0].name, [e.name for e in experiments[1:]])

    host = exp("t1", {"holdout": {"rmse_proposed": 0.5, "epoch": 3, "n_frames": 10, "convergence.n_still_improving": 1}})
    part = exp("c3", {"holdout": {"rmse_comparison3": 0.7, "epoch": 9, "n_frames": 10, "convergence.n_still_improving": 1}})
    cfg = OmegaConf.create({"dataset": {"report_joined": {"t1": ["c3"]}}})
    pairs = joined_experiments(cfg, [host, part])
    assert [(h.name, [g.name for g in gs]) for h, gs in pairs] == [("t1", ["c3"])]
    joined = {"rmse_proposed": 0.5, "epoch": 3, "n_frames": 10, "convergence.n_still_improving": 2, "rmse_comparison3": 0.7}
    assert joined_of(host, part) == [("holdout", joined)]
    assert [(h.name, gs) for h, gs in joined_experiments(cfg, [host])] == [("t1", [])]
    with pytest.raises(ValueError, match="both report"):
        joined_of(host, exp("c3", {"holdout": {"rmse_proposed": 0.1}}))
    with pytest.raises(ValueError, match="both report"):
        joined_of(host, exp("c3", {"holdout": {"n_frames": 12}}))
    with pytest.raises(ValueError, match="no completed fold"):
        joined_of(host, exp("c3", {"other": {"rmse_comparison3": 0.1}}))


def test_the_tidy_table_keeps_a_skipped_fold_and_the_experiments_own_metrics():
    """A fold the fold loop skipped (no metrics, its reason tagged) is one row of the tidy table, so
    every fold of the protocol is listed; the parent run's metrics are the rows with fold None."""
    from types import SimpleNamespace

    from pipelines.tracking import experiment_metrics, fold_metrics, fold_runs, results_table
    from pipelines.tracking.queries import ExperimentRuns

    def run(name, tags, metrics):
        return SimpleNamespace(data=SimpleNamespace(tags=tags, metrics=metrics),
                               info=SimpleNamespace(run_name=name, run_id=f"id-{name}", artifact_uri=f"file:///a/{name}"))

    parent = run("e", {"surgforce.size": "smoke"}, {"rmse.mean": 0.4, "rmse.sd": 0.1})
    folds = [run("f0", {"surgforce.fold": "tissue_a"}, {"rmse": 0.3, "r2": 0.9}),
             run("f1", {"surgforce.fold": "tissue_b", "surgforce.skipped": "one recording"}, {}),
             run("f2", {"surgforce.fold": "tissue_c"}, {"rmse": 0.5})]
    tidy = results_table(None, [ExperimentRuns("e", parent, folds)])
    assert len(tidy) == 2 + 1 + 1 + 2
    assert fold_metrics(tidy, "e") == [("tissue_a", {"r2": 0.9, "rmse": 0.3}), ("tissue_b", {}), ("tissue_c", {"rmse": 0.5})]
    assert experiment_metrics(tidy, "e") == {"rmse.mean": 0.4, "rmse.sd": 0.1}
    runs = fold_runs(tidy, "e")
    assert runs["fold"].tolist() == ["tissue_a", "tissue_b", "tissue_c"] and runs["run_id"].tolist() == ["id-f0", "id-f1", "id-f2"]
    assert runs["skipped"].tolist()[1] == "one recording" and runs["skipped"].drop(1).isna().all()
    assert set(tidy["size"]) == {"smoke"} and set(tidy.loc[tidy["fold"].isna(), "run_id"]) == {"id-e"}
