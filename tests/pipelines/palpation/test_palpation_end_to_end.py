"""The palpation family end to end on the smoke size: train.py with the variants protocol (Table IV:
5-fold baseline, leave one tissue out, three axes), mlflow nested runs per variant and fold,
evaluate.py regenerating the table from mlflow."""

from __future__ import annotations

import json

import pytest
from mlflow.tracking import MlflowClient

from tests.pipelines.test_end_to_end import run_cli

pytestmark = pytest.mark.slow


def test_palpation_table4_through_mlflow(tmp_path):
    run_cli("train.py", ["experiment=palpation_table4", "size=smoke", "trainer.max_epochs=1", "trainer.enable_progress_bar=false"], tmp_path)
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-palpation")
    parent = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")[0]
    assert parent.info.status == "FINISHED"
    for key in ("fz_baseline/r2_fz.mean", "fz_unseen_tissue/rmse_fz.mean", "combined/r2_fx.mean"):
        assert key in parent.data.metrics, key
    children = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parent.info.run_id}'", max_results=100)
    names = sorted(c.data.tags["surgforce.fold"] for c in children)
    assert len(names) == 5 + 4 + 5 + 4 + 4 and "fz_unseen_tissue/out_T150" in names and "combined/fold4" in names
    assert "ridge_imu_unseen_tissue/out_T120" in names and "mean_unseen_tissue/out_T250" in names  # baselines on the same folds
    unseen = next(c for c in children if c.data.tags["surgforce.fold"] == "fz_unseen_tissue/out_T150")
    assert unseen.data.tags["surgforce.variant"] == "fz_unseen_tissue"
    assert {"predictions.csv", "recording_metrics.csv", "force_crops.png"} <= {a.path for a in client.list_artifacts(unseen.info.run_id)}
    fold = json.loads((tmp_path / "reports/palpation/palpation_table4/folds.json").read_text())
    out = next(f for f in fold if f["name"] == "fz_unseen_tissue/out_T150")
    assert all("-T150-" in r for r in out["test"]) and not any("-T150-" in r for r in out["train"] + out["val"])
    assert (tmp_path / "reports/palpation/palpation_table4/table4_unseen_tissue_three_axis.md").exists()

    run_cli("evaluate.py", ["dataset=palpation", "mode=tables", "size=smoke", "tables.experiments=[palpation_table4]"], tmp_path)
    table = (tmp_path / "reports/palpation_tables/palpation_table4/table4_unseen_tissue_three_axis.md").read_text()
    for row in ("Fz baseline", "Fz unseen tissue", "Fz unseen tissue, ridge on IMU", "Fz combined", "Fy combined", "Fx combined"):
        assert row in table, row
    assert "MixedLM" in table  # Table IV's test groups the recordings by operator
    summary = (tmp_path / "reports/palpation_tables/palpation_table4/table4_unseen_tissue_three_axis_summary.md").read_text()
    assert "ridge_imu_unseen_tissue (baseline)" in summary and "◀ best" in summary
    assert (tmp_path / "data/feature_cache").exists()  # features were cached, once


def test_identical_configurations_agree_across_experiments_and_variants(tmp_path):
    """A fold's result depends on the seed and the fold, not on what ran before it: the same model
    as variant 'a' (first), as variant 'b' (after a different model) and in an experiment of its
    own gives the same metrics."""
    from omegaconf import OmegaConf

    from pipelines.fold_loop import run_experiment
    from tests.conftest import compose_cfg, tmp_overrides

    def experiment(name: str, variants: dict) -> dict[str, float]:
        cfg = compose_cfg("train", ["dataset=palpation", "model=palpation/visual_inertial", "protocol=variants_kfold_balanced", f"name={name}", "size=smoke",
                                    "trainer.max_epochs=2", "trainer.enable_progress_bar=false",
                                    "model.backbone=resnet18", "model.weights=none", "model.input_size=32",
                                    "protocol.base.n_splits=2", *tmp_overrides(tmp_path)])
        cfg.protocol.variants = OmegaConf.create(variants)
        return run_experiment(cfg)

    both = experiment("with_variants", {"a": {"overrides": []}, "gru": {"overrides": ["model.temporal=gru"]}, "b": {"overrides": []}})
    alone = experiment("alone", {"a": {"overrides": []}})
    for key in ("r2_fz.mean", "rmse_fz.mean", "r2_fz.sd"):
        assert both[f"a/{key}"] == pytest.approx(both[f"b/{key}"], abs=1e-9), key
        assert both[f"a/{key}"] == pytest.approx(alone[f"a/{key}"], abs=1e-9), key
    assert both["gru/r2_fz.mean"] != pytest.approx(both["a/r2_fz.mean"], abs=1e-6)
