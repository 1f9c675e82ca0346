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

import pipelines.fold_loop as fold_loop
from tests.conftest import ROOT, compose_cfg, tmp_overrides

pytestmark = pytest.mark.slow


def run_cli(script: str, args: list[str], tmp: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, script, *args, f"paths.root={tmp}", f"tracking.uri=sqlite:///{tmp}/mlflow.db", f"hydra.run.dir={tmp}/outputs"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def test_train_and_evaluate_cli(tmp_path):
    common = ["size=smoke", "trainer.max_epochs=2", "trainer.enable_progress_bar=false"]
    run_cli("train.py", ["experiment=scleral_lstm_h500", *common], tmp_path)
    run_cli("train.py", ["experiment=scleral_lstm_h250", *common], tmp_path)
    run_cli("train.py", ["experiment=scleral_threshold_tuned_h500", *common], tmp_path)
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
    folds = json.loads((tmp_path / "reports/scleral_lstm_h500/folds.json").read_text())
    assert folds[0]["test"] and not set(folds[0]["test"]) & set(folds[0]["train"])

    ck = tmp_path / "checkpoints"
    run_cli("evaluate.py", ["mode=replay", "replay.reps=1", "replay.users=[U1]", "size=smoke",
                            f"replay.checkpoints.C2={ck}/scleral_lstm_h250/holdout/best.ckpt",
                            f"replay.checkpoints.C3={ck}/scleral_lstm_h500/holdout/best.ckpt"], tmp_path)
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
    leftover = tmp_path / "reports/scleral_lstm_h500/fold_9/predictions.csv"
    leftover.parent.mkdir(parents=True)
    leftover.write_text("recording_id,t,prob,score,label\nNOT-IN-STORE,10,0.9,0.9,1\n")

    run_cli("evaluate.py", ["mode=tables", "size=smoke", "tables.experiments=[scleral_lstm_h500,scleral_lstm_h250,scleral_threshold_tuned_h500]"], tmp_path)
    tables = tmp_path / "reports/scleral_tables"
    table = (tables / "model_comparison.md").read_text()
    assert "scleral_lstm_h500" in table and "scleral_lstm_h250" in table and "beta_react" in table and "**" in table
    assert "vs scleral_threshold_tuned_h500" in table  # the model's margin over the strongest baseline of its horizon
    assert (tables / "table1_alpha_from_runs.csv").exists() and (tables / "operating_curves.png").exists()
    matched = (tables / "matched_false_alarm_rate.md").read_text()
    assert "VALIDATION" in matched and "scleral_threshold_tuned_h500" in matched
    equal = pd.read_csv(tables / "equal_test_false_alarm_rate.csv")
    assert {"scleral_lstm_h500", "scleral_threshold_tuned_h500"} <= set(equal["experiment"]) and "deployed: beta_react" in equal.columns

    run_cli("evaluate.py", ["mode=checkpoint", f"checkpoint.path={ck}/scleral_lstm_h500/holdout/best.ckpt",
                            f"checkpoint.store={tmp_path}/data/scleral_smoke.h5"], tmp_path)
    assert "beta" in json.loads((tmp_path / "reports/scleral_checkpoint/checkpoint_metrics.json").read_text())


def test_resume_skips_completed_folds(tmp_path, monkeypatch):
    cfg = compose_cfg("train", ["model=scleral/threshold", "protocol=kfold_trial", "protocol.n_splits=3", "size=smoke", "name=resume_test",
                                "trainer.enable_progress_bar=false", *tmp_overrides(tmp_path)])
    real = fold_loop.run_fold
    calls: list[str] = []

    def crashing(cfg_, family, store, fold, *a, **k):
        calls.append(fold.name)
        if fold.name == "fold1" and calls.count("fold1") == 1:
            raise RuntimeError("simulated crash")
        return real(cfg_, family, store, fold, *a, **k)

    monkeypatch.setattr(fold_loop, "run_fold", crashing)
    with pytest.raises(RuntimeError, match="simulated crash"):
        fold_loop.run_experiment(cfg)
    first = fold_loop.run_experiment(cfg)
    assert calls == ["fold0", "fold1", "fold1", "fold2"]
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-scleral")
    parents = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
    children = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parents[0].info.run_id}'")
    assert sorted(c.info.status for c in children) == ["FAILED", "FINISHED", "FINISHED", "FINISHED"]
    assert first["n_test_recordings.mean"] > 0


def test_a_sigkilled_fold_run_is_marked_killed_and_the_resumed_metrics_have_the_uninterrupted_keys(tmp_path, monkeypatch):
    """A SIGKILL ends the process before it marks its runs: simulated by a crash in fold 1 whose run is
    left RUNNING (``Tracker.fail`` does nothing). The resumed experiment marks that run KILLED beside
    the one that completes the fold, and its metrics file has exactly the keys (and fold 0's values)
    of an uninterrupted run: not the training curves Lightning logged into fold 0's run."""
    import json

    from pipelines.tracking import Tracker

    def cfg_for(root):
        return compose_cfg("train", ["experiment=scleral_lstm_h500", "protocol=kfold_trial", "protocol.n_splits=2", "size=smoke",
                                     "trainer.max_epochs=1", "trainer.enable_progress_bar=false", *tmp_overrides(root)])

    whole = fold_loop.run_experiment(cfg_for(tmp_path / "whole"))
    real, calls = fold_loop.run_fold, []

    def killed(cfg_, family, store, fold, *a, **k):
        calls.append(fold.name)
        if fold.name == "fold1" and calls.count("fold1") == 1:
            raise KeyboardInterrupt("SIGKILL")
        return real(cfg_, family, store, fold, *a, **k)

    monkeypatch.setattr(fold_loop, "run_fold", killed)
    with monkeypatch.context() as m:
        m.setattr(Tracker, "fail", lambda self, run_id, stopped=None: None)   # a killed process marks nothing
        with pytest.raises(KeyboardInterrupt):
            fold_loop.run_experiment(cfg_for(tmp_path / "killed"))
    resumed = fold_loop.run_experiment(cfg_for(tmp_path / "killed"))
    assert calls == ["fold0", "fold1", "fold1"]
    assert sorted(resumed) == sorted(whole)
    files = {n: json.loads((tmp_path / n / "reports/metrics/scleral_lstm_h500.json").read_text()) for n in ("whole", "killed")}
    assert sorted(files["killed"]) == sorted(files["whole"])
    client = MlflowClient(f"sqlite:///{tmp_path}/killed/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-scleral")
    (parent,) = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")
    folds = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parent.info.run_id}' and tags.`surgforce.kind` = 'fold'")
    by_fold = {}
    for f in folds:
        by_fold.setdefault(f.data.tags["surgforce.fold"], []).append(f.info.status)
    assert sorted(by_fold["fold0"]) == ["FINISHED"] and sorted(by_fold["fold1"]) == ["FINISHED", "KILLED"]
    assert not any(f.info.status == "RUNNING" for f in folds) and parent.info.status == "FINISHED"


def test_same_seed_same_metrics(tmp_path):
    def run(sub):
        cfg = compose_cfg("train", ["experiment=scleral_lstm_h500", "size=smoke", "trainer.max_epochs=2", "resume=false",
                                    "trainer.enable_progress_bar=false", *tmp_overrides(tmp_path / sub)])
        return fold_loop.run_experiment(cfg)

    a, b = run("a"), run("b")
    for key in ("beta.mean", "auroc.mean", "f1.mean", "false_alarms_per_min.mean"):
        assert a[key] == b[key], key


def test_interrupted_fold_resumes_from_last_checkpoint(tmp_path, monkeypatch):
    import lightning as L

    from models.scleral.warning_module import WarningModule

    cfg = compose_cfg("train", ["experiment=scleral_lstm_h500", "size=smoke", "trainer.max_epochs=3", "callbacks.early_stopping_patience=0",
                                "trainer.enable_progress_bar=false", *tmp_overrides(tmp_path)])
    seen: list[tuple[str | None, int]] = []
    real_fit = L.Trainer.fit

    def recording_fit(self, model, *a, ckpt_path=None, **k):
        seen.append((ckpt_path, -1))
        return real_fit(self, model, *a, ckpt_path=ckpt_path, **k)

    def crash_after_first_epoch(self):
        seen.append((None, self.current_epoch))
        if self.current_epoch == 1 and sum(1 for c, e in seen if e == 1) == 1:
            raise RuntimeError("power cut")

    monkeypatch.setattr(L.Trainer, "fit", recording_fit)
    monkeypatch.setattr(WarningModule, "on_train_epoch_end", crash_after_first_epoch, raising=False)
    with pytest.raises(RuntimeError, match="power cut"):
        fold_loop.run_experiment(cfg)
    assert (tmp_path / "checkpoints/scleral_lstm_h500/holdout/last.ckpt").exists()
    fold_loop.run_experiment(cfg)
    fits = [c for c, e in seen if e == -1]
    assert fits[0] is None and fits[1].endswith("last.ckpt")
    epochs_after_resume = [e for c, e in seen[seen.index((fits[1], -1)):] if e >= 0]
    assert epochs_after_resume[0] >= 1  # continued, did not start again at epoch 0
