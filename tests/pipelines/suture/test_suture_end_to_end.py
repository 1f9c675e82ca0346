"""The suture family end to end on the smoke size: train.py experiment=suture_table1 (unseen views)
logs a parent run with one nested fold run holding every method's RMSE / Max-AE per view and per
skin x condition (test and val/), writes Tables 1 and 2, the traces and the error-vs-view plot;
evaluate.py regenerates the tables from mlflow; a rerun resumes from the stages' checkpoints."""

from __future__ import annotations

import json
import logging

import pytest
from mlflow.tracking import MlflowClient

from tests.conftest import evaluate_in_process
from tests.pipelines.test_end_to_end import in_tmp, run_cli

pytestmark = pytest.mark.slow

FAST = ["size=smoke", "trainer.max_epochs=1", "trainer.enable_progress_bar=false", "model.encoder.frames_per_epoch=60",
        "model.proposed.windows_per_epoch=128", "model.comparison1.windows_per_epoch=128", "model.lstm_position.windows_per_epoch=128",
        "model.encoder_imagenet.input_hw=[64,64]"]   # Lite0 (stride 32) on 2 x 2 cells: that the stages run, not how well


def test_suture_table1_through_mlflow(tmp_path, caplog):
    # suture_table2_imagenet: suture_table1 (make repro) plus the two ImageNet Lite0 stages (studies pipeline)
    run_cli("train.py", ["experiment=suture_table2_imagenet", "name=suture_table1", *FAST], tmp_path)
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-suture")
    parent = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")[0]
    assert parent.info.status == "FINISHED"
    (fold,) = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parent.info.run_id}'")
    m = fold.data.metrics
    for meth in ("proposed", "comparison1", "comparison2", "comparison3", "mean", "ridge_position", "lstm_position",
                 "proposed_imagenet", "comparison2_imagenet"):
        for key in (f"rmse_{meth}", f"maxae_{meth}", f"rmse_{meth}.v90", f"rmse_{meth}.Skin2.c1", f"val/rmse_{meth}"):
            assert key in m, key
    assert m["view_distance.v90"] == 15.0 and m["view_distance.v55"] == 5.0 and m["view_distance.v30"] == 15.0
    assert not any(k.startswith("rmse_proposed.v75") for k in m)            # no training view is tested
    assert "encoder-train_loss" in m and "proposed-train_loss" in m          # the stages' own curves
    arts = {a.path for a in client.list_artifacts(fold.info.run_id)}
    assert {"predictions.csv", "traces.png", "error_vs_view.png"} <= arts
    # one nested run per stage under the fold's run: params, curves, the methods' metrics, the checkpoint
    stages = {r.data.tags["surgforce.stage"]: r for r in client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{fold.info.run_id}'")}
    assert set(stages) == {"encoder", "proposed", "comparison1", "comparison3", "mean", "ridge_position", "lstm_position",
                           "encoder_imagenet", "proposed_imagenet"}
    assert "train_loss" in stages["lstm_position"].data.metrics and stages["lstm_position"].data.params["hparams.feature_dim"] == "0"
    enc = stages["encoder"]
    assert enc.data.tags["surgforce.kind"] == "stage" and enc.info.status == "FINISHED" and enc.data.params["hparams.encoder"] == "inception_resnet"
    assert enc.data.params["hparams.encoder_kwargs.blocks"] == "[3, 5, 3]"
    assert "train_loss" in enc.data.metrics and enc.data.metrics["rmse_comparison2"] == m["rmse_comparison2"]
    assert "val/rmse_comparison2" in enc.data.metrics and "rmse_proposed" not in enc.data.metrics
    assert stages["proposed"].data.metrics["rmse_proposed.v90"] == m["rmse_proposed.v90"]
    assert "checkpoint/best.ckpt" in {a.path for a in client.list_artifacts(enc.info.run_id, "checkpoint")}
    assert "checkpoint/baseline.npz" in {a.path for a in client.list_artifacts(stages["ridge_position"].info.run_id, "checkpoint")}
    folds = json.loads((tmp_path / "reports/suture/suture_table1/folds.json").read_text())
    assert not any("-v75-" in r or "-v60-" in r or "-v45-" in r for r in folds[0]["test"])
    report = tmp_path / "reports/suture/suture_table1"
    for name in ("table1_skins_conditions.md", "table2_methods_views.md", "error_vs_view.png"):
        assert (report / name).exists(), name
    t2 = (report / "table2_methods_views.md").read_text()
    assert "Ridge on tool position (baseline)" in t2 and "LSTM on tool position alone (baseline)" in t2
    assert "chosen on the validation RMSE" in t2 and "All views (pooled)" in t2
    metrics = json.loads((tmp_path / "reports/metrics/suture/suture_table1.json").read_text())
    assert "val/rmse_proposed.mean" in metrics and "rmse_proposed.mean" in metrics

    run_cli("evaluate.py", ["dataset=suture", "mode=tables", "size=smoke"], tmp_path)
    t2 = (tmp_path / "reports/suture_tables/suture_table1/table2_methods_views.md").read_text()
    for row in ("Proposed network", "Comparison network 3", "Training-mean force (baseline)", "90°", "All views"):
        assert row in t2, row
    t1 = (tmp_path / "reports/suture_tables/suture_table1/table1_skins_conditions.md").read_text()
    assert "All test dataset" in t1 and "Skin2" in t1

    # the tables of any completed suture experiment, by name, into the evaluate job's own report folder
    # (reports/<name>/: the training run's folder is its stage's DVC output)
    # (evaluate.py's body in this process: its command line ran above)
    evaluate_in_process(["dataset=suture", "mode=tables", "size=smoke", "name=suture_table1", *in_tmp(tmp_path)])
    assert (tmp_path / "reports/suture_table1/table2_methods_views.md").read_text() == t2
    with caplog.at_level(logging.ERROR), pytest.raises(SystemExit) as refused:
        evaluate_in_process(["dataset=suture", "mode=tables", "name=suture_nothing", *in_tmp(tmp_path)])
    assert refused.value.code == 1 and "suture_nothing" in caplog.text
