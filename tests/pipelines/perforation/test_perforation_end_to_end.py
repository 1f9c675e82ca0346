"""The perforation family end to end on the smoke size: train.py (SVM, forward-filter SVM, GRU, force-ratio rule),
evaluate.py (Table I from mlflow, exploration study), mlflow contents, resuming a crashed run."""

from __future__ import annotations

import json

import pytest
from mlflow.tracking import MlflowClient

import pipelines.fold_loop as fold_loop
from models.perforation.risk_svm import RiskSVM
from tests.conftest import compose_cfg, evaluate_in_process, tmp_overrides
from tests.pipelines.test_end_to_end import in_tmp, run_cli

pytestmark = pytest.mark.slow


def test_perforation_train_and_evaluate_cli(tmp_path):
    # one process, four jobs (a multirun over the experiment alone keeps each job's single-run paths and names;
    # the epoch budget is the GRU's, the SVMs and the rule have none)
    run_cli("train.py", ["-m", "experiment=perforation_table1,perforation_online,perforation_gru,perforation_force_ratio", "size=smoke",
                         "trainer.max_epochs=1", "trainer.enable_progress_bar=false", f"hydra.sweep.dir={tmp_path}/multirun"], tmp_path)
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-perforation")
    parents = {r.data.tags["surgforce.experiment"]: r for r in client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")}
    assert set(parents) == {"perforation_table1", "perforation_online", "perforation_gru", "perforation_force_ratio"}
    parent = parents["perforation_table1"]
    for key in ("acc_level0.mean", "acc_level2.mean", "balanced_accuracy.mean", "online.acc_level0.mean", "cm_2_2.mean"):
        assert key in parent.data.metrics, key
    assert "online.acc_level0.mean" not in parents["perforation_online"].data.metrics  # its own evaluation is online
    children = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parent.info.run_id}'")
    assert sorted(c.data.tags["surgforce.fold"] for c in children) == ["fold0", "fold1", "fold2", "fold3"]
    fold = children[0]
    arts = {a.path for a in client.list_artifacts(fold.info.run_id)}
    assert {"predictions.csv", "confusion.png", "best.skops"} <= arts and any(a.startswith("timeline_") for a in arts)
    tables = {a.path for a in client.list_artifacts(parent.info.run_id, "tables")}
    assert "tables/table1_cross_validation.md" in tables and "tables/confusion_all_folds.png" in tables
    gru_child = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parents['perforation_gru'].info.run_id}'")[0]
    assert "train_loss" in gru_child.data.metrics and "best.ckpt" in {a.path for a in client.list_artifacts(gru_child.info.run_id)}
    folds = json.loads((tmp_path / "reports/perforation/perforation_table1/folds.json").read_text())
    assert sorted(r for f in folds for r in f["test"]) == sorted({r for f in folds for r in f["train"] + f["test"]})

    # the GRU is a study (studies/dvc.yaml), not in dataset.report_experiments: name the experiments as that stage does
    # (evaluate.py's body in this process; its command line runs the exploration study below)
    evaluate_in_process(["dataset=perforation", "mode=tables", "size=smoke",
                         "tables.experiments=[perforation_table1,perforation_online,perforation_gru,perforation_force_ratio]", *in_tmp(tmp_path)])
    rep = tmp_path / "reports/perforation_tables"
    table1 = (rep / "perforation_table1/table1_cross_validation.md").read_text()
    assert "Ave." in table1 and "Risk level 2" in table1
    comparison = (rep / "model_comparison.md").read_text()
    assert all(n in comparison for n in ("perforation_table1", "perforation_online", "perforation_gru", "perforation_force_ratio"))
    assert "margin bal. acc. vs perforation_force_ratio (pp)" in comparison and "**best**" in comparison and "paired t" in comparison
    assert "Level-1 samples are" in comparison and "0.45 %" in comparison
    rule_child = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parents['perforation_force_ratio'].info.run_id}'")[0]
    assert "best.json" in {a.path for a in client.list_artifacts(rule_child.info.run_id)}

    ckpt = tmp_path / "checkpoints/perforation/perforation_online/fold0/best.skops"
    run_cli("evaluate.py", ["dataset=perforation", "mode=exploration", "exploration.subjects=[S1,S2]", "exploration.presses=4",
                            f"exploration.checkpoint={ckpt}"], tmp_path)
    out = tmp_path / "reports/perforation_exploration"
    table2 = (out / "table2_user_experiment.md").read_text()
    assert "Conventional force feedback system" in table2 and "Force-ratio rule in the loop (baseline)" in table2
    summary = json.loads((tmp_path / "reports/metrics/perforation_exploration.json").read_text())
    assert summary["n_subjects"] == 2 and "perforated_subjects.detector" in summary and "perforated_subjects.rule" in summary
    assert list(out.glob("session_detector_*.png"))


def test_perforation_resume_loads_fitted_folds(tmp_path, monkeypatch):
    """A crash after fold2's SVM was fitted and saved: resuming skips fold0-1, loads fold2's model
    instead of fitting it again, and fits fold3."""
    from pipelines.families.perforation.adapter import PerforationFamily

    cfg = compose_cfg("train", ["experiment=perforation_table1", "size=smoke", *tmp_overrides(tmp_path)])
    real_eval = PerforationFamily.evaluate
    crashes: list[str] = []

    def crashing_eval(self, cfg_, dm, preds, out_dir):
        if out_dir.name == "fold2" and not crashes:
            crashes.append(out_dir.name)
            raise RuntimeError("simulated crash")
        return real_eval(self, cfg_, dm, preds, out_dir)

    monkeypatch.setattr(PerforationFamily, "evaluate", crashing_eval)
    with pytest.raises(RuntimeError, match="simulated crash"):
        fold_loop.run_experiment(cfg)
    assert (tmp_path / "checkpoints/perforation/perforation_table1/fold2/best.skops").exists()
    fits: list[int] = []
    real_fit = RiskSVM.fit

    def counting_fit(self, X, y):
        fits.append(len(y))
        return real_fit(self, X, y)

    monkeypatch.setattr(RiskSVM, "fit", counting_fit)
    agg = fold_loop.run_experiment(cfg)
    assert len(fits) == 1  # only fold3 is fitted; fold2 is loaded from its checkpoint
    assert agg["acc_level0.mean"] > 0.5 and agg["n_test_recordings.mean"] == 1
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-perforation")
    parents = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
