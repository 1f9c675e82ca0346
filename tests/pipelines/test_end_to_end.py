"""End to end on the smoke size: train.py / evaluate.py as a user runs them, mlflow contents,
resuming after a crash, determinism."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from mlflow.tracking import MlflowClient

from tests.conftest import ROOT, evaluate_in_process

pytestmark = pytest.mark.slow


def in_tmp(tmp: Path) -> list[str]:
    """Overrides that keep a command's files, runs and Hydra folder under ``tmp``."""
    return [f"paths.root={tmp}", f"tracking.uri=sqlite:///{tmp}/mlflow.db", f"hydra.run.dir={tmp}/outputs"]


def run_cli(script: str, args: list[str], tmp: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, script, *args, *in_tmp(tmp)]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def test_train_and_evaluate_cli(tmp_path):
    common = ["size=smoke", "trainer.max_epochs=2", "trainer.enable_progress_bar=false"]
    # one process, three jobs (a multirun over the experiment alone keeps each job's single-run paths and names)
    run_cli("train.py", ["-m", "experiment=scleral_lstm_h500,scleral_lstm_h250,scleral_threshold_tuned_h500", *common,
                         f"hydra.sweep.dir={tmp_path}/multirun"], tmp_path)
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-scleral")
    parents = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")
    assert {r.data.tags["surgforce.experiment"] for r in parents} == {"scleral_lstm_h500", "scleral_lstm_h250", "scleral_threshold_tuned_h500"}
    tuned = next(r for r in parents if r.data.tags["surgforce.experiment"] == "scleral_threshold_tuned_h500")
    assert 0.0 < tuned.data.metrics["tuned.level_mN.mean"] < 400.0  # the level chosen on the validation recordings
    parent = next(r for r in parents if r.data.tags["surgforce.experiment"] == "scleral_lstm_h500")
    assert parent.info.status == "FINISHED"
    for key in ("alpha.mean", "beta.mean", "false_alarms_per_min.mean", "auroc.mean", "n_predicted.mean"):
        assert key in parent.data.metrics, key
    # an undefined metric (no predicted event after 2 epochs: no warning time) is left out, not logged as NaN
    assert ("warning_time_median_s.mean" in parent.data.metrics) == (parent.data.metrics["n_predicted.mean"] > 0)
    assert parent.data.params["dataset.label.horizon_ms"] == "500"
    children = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parent.info.run_id}'")
    assert len(children) == 1 and children[0].data.tags["surgforce.fold"] == "holdout"
    fold = children[0]
    for key in ("alpha", "beta", "false_alarms_per_min", "precision", "recall", "f1", "auroc", "train_loss", "val_loss"):
        assert key in fold.data.metrics, key
    assert ("warning_time_median_s" in fold.data.metrics) == (fold.data.metrics["n_predicted"] > 0)
    arts = {a.path for a in client.list_artifacts(fold.info.run_id)}
    assert "predictions.csv" in arts and "best.ckpt" in arts and any(a.startswith("timeline_") for a in arts)
    assert {a.path for a in client.list_artifacts(parent.info.run_id)} >= {"config.json", "folds.json", "tables"}
    folds = json.loads((tmp_path / "reports/scleral/scleral_lstm_h500/folds.json").read_text())
    assert folds[0]["test"] and not set(folds[0]["test"]) & set(folds[0]["train"])

    ck = tmp_path / "checkpoints"
    run_cli("evaluate.py", ["mode=replay", "replay.reps=1", "replay.users=[U1]", "size=smoke",
                            f"replay.checkpoints.C2={ck}/scleral/scleral_lstm_h250/holdout/best.ckpt",
                            f"replay.checkpoints.C3={ck}/scleral/scleral_lstm_h500/holdout/best.ckpt"], tmp_path)
    rep = tmp_path / "reports/scleral_replay"
    for name in ("table1_alpha", "table2_beta", "table3_warning_time", "operating_time", "alarm_costs"):
        assert (rep / f"{name}.md").exists() and (rep / f"{name}.csv").exists()
    summary = json.loads((tmp_path / "reports/metrics/scleral_replay.json").read_text())
    assert 1.0 < summary["calibration_rmse_mN"] < 3.5 and "alpha.C3" in summary
    assert "alpha.C1m" in summary and 100.0 <= summary["matched_level_mN.C1m"] <= 160.0  # the alarm-rate-matched condition
    assert all(0.0 <= summary[f"judged_false_share.{c}"] <= 1.0 for c in ("C1", "C1m", "C2", "C3") if f"judged_false_share.{c}" in summary)
    costs = (rep / "alarm_costs.md").read_text()
    assert "judged_false_%" in costs and f"validation recordings of scleral_lstm_h500/{folds[0]['name']}" in costs  # C1m matched on val
    # a leftover fold of another run under the experiment's reports: the tables must not read it
    leftover = tmp_path / "reports/scleral/scleral_lstm_h500/fold_9/predictions.csv"
    leftover.parent.mkdir(parents=True)
    leftover.write_text("recording_id,t,prob,score,label\nNOT-IN-STORE,10,0.9,0.9,1\n")

    # the tables and a checkpoint's evaluation: evaluate.py's body in this process (its command line ran above)
    evaluate_in_process(["mode=tables", "size=smoke", "tables.experiments=[scleral_lstm_h500,scleral_lstm_h250,scleral_threshold_tuned_h500]",
                         *in_tmp(tmp_path)])
    tables = tmp_path / "reports/scleral_tables"
    table = (tables / "model_comparison.md").read_text()
    assert "scleral_lstm_h500" in table and "scleral_lstm_h250" in table and "beta_react" in table and "**" in table
    assert "vs scleral_threshold_tuned_h500" in table  # the model's margin over the strongest baseline of its horizon
    assert (tables / "table1_alpha_from_runs.csv").exists() and (tables / "operating_curves.png").exists()
    matched = (tables / "matched_false_alarm_rate.md").read_text()
    assert "VALIDATION" in matched and "scleral_threshold_tuned_h500" in matched
    equal = pd.read_csv(tables / "equal_test_false_alarm_rate.csv")
    assert {"scleral_lstm_h500", "scleral_threshold_tuned_h500"} <= set(equal["experiment"]) and "deployed: beta_react" in equal.columns

    evaluate_in_process(["mode=checkpoint", f"checkpoint.path={ck}/scleral/scleral_lstm_h500/holdout/best.ckpt",
                         f"checkpoint.store={tmp_path}/data/scleral_smoke.h5", *in_tmp(tmp_path)])
    assert "beta" in json.loads((tmp_path / "reports/scleral_checkpoint/checkpoint_metrics.json").read_text())
