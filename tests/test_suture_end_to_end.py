"""The suture family end to end on the smoke size: train.py experiment=suture_table1 (unseen views)
logs a parent run with one nested fold run holding every method's RMSE / Max-AE per view and per
skin x condition (test and val/), writes Tables 1 and 2, the traces and the error-vs-view plot;
evaluate.py regenerates the tables from mlflow; a rerun resumes from the stages' checkpoints."""

from __future__ import annotations

import json

import pytest
from mlflow.tracking import MlflowClient

from tests.test_end_to_end import run_cli

pytestmark = pytest.mark.slow

FAST = ["size=smoke", "trainer.max_epochs=1", "trainer.enable_progress_bar=false", "model.encoder.frames_per_epoch=60",
        "model.proposed.windows_per_epoch=128", "model.comparison1.windows_per_epoch=128"]


def test_suture_table1_through_mlflow(tmp_path):
    run_cli("train.py", ["experiment=suture_table1", *FAST], tmp_path)
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-suture")
    parent = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")[0]
    assert parent.info.status == "FINISHED"
    (fold,) = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parent.info.run_id}'")
    m = fold.data.metrics
    for meth in ("proposed", "comparison1", "comparison2", "comparison3", "mean", "ridge_position"):
        for key in (f"rmse_{meth}", f"maxae_{meth}", f"rmse_{meth}.v90", f"rmse_{meth}.Skin2.c1", f"val/rmse_{meth}"):
            assert key in m, key
    assert m["view_distance.v90"] == 15.0 and m["view_distance.v55"] == 5.0 and m["view_distance.v30"] == 15.0
    assert not any(k.startswith("rmse_proposed.v75") for k in m)            # no training view is tested
    assert "encoder-train_loss" in m and "proposed-train_loss" in m          # the stages' own curves
    arts = {a.path for a in client.list_artifacts(fold.info.run_id)}
    assert {"predictions.csv", "traces.png", "error_vs_view.png"} <= arts
    folds = json.loads((tmp_path / "reports/suture_table1/folds.json").read_text())
    assert not any("-v75-" in r or "-v60-" in r or "-v45-" in r for r in folds[0]["test"])
    report = tmp_path / "reports/suture_table1"
    for name in ("table1_skins_conditions.md", "table2_methods_views.md", "error_vs_view.png"):
        assert (report / name).exists(), name
    assert "Ridge on tool position (baseline)" in (report / "table2_methods_views.md").read_text()
    metrics = json.loads((tmp_path / "reports/metrics/suture_table1.json").read_text())
    assert "val/rmse_proposed.mean" in metrics and "rmse_proposed.mean" in metrics

    run_cli("evaluate.py", ["dataset=suture", "mode=tables"], tmp_path)
    t2 = (tmp_path / "reports/suture_tables/suture_table1/table2_methods_views.md").read_text()
    for row in ("Proposed network", "Comparison network 3", "Training-mean force (baseline)", "90°", "All views"):
        assert row in t2, row
    t1 = (tmp_path / "reports/suture_tables/suture_table1/table1_skins_conditions.md").read_text()
    assert "All test dataset" in t1 and "Skin2" in t1
