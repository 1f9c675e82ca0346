"""The fold loop's generic behaviour on the tiny family (two stages per fold, seconds to train):
resuming skips completed folds, a killed fold's run is marked KILLED and the resumed metrics equal an
uninterrupted run's, the same seed gives the same metrics, an interrupted stage continues from its
``last.ckpt``, a crash in the second stage resumes with the first loaded, a fold the family cannot
run is skipped and recorded. In process (``run_experiment``): train.py's own start is tested in
tests/pipelines/test_plugin_family.py."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

import pipelines.fold_loop as fold_loop
from tests.conftest import ROOT, compose_cfg, tmp_overrides

pytestmark = pytest.mark.slow   # each trains the tiny family's folds

TINY = [f"hydra.searchpath=[file://{ROOT / 'tests' / 'tiny_family' / 'conf'}]", "experiment=tiny_two_stage", "size=smoke",
        "trainer.enable_progress_bar=false"]
EXPERIMENT = "surgforce-tiny"


def tiny_cfg(root: Path, *overrides: str):
    return compose_cfg("train", [*TINY, *overrides, *tmp_overrides(root)])


def fail_first_attempt(monkeypatch, fold_name: str, error: BaseException) -> list[str]:
    """Make the fold loop's first attempt at ``fold_name`` raise ``error`` (later ones run); the fold
    names it is asked to run, in order."""
    real, calls = fold_loop.run_fold, []

    def run_fold(cfg_, family, store, fold, *a, **k):
        calls.append(fold.name)
        if fold.name == fold_name and calls.count(fold_name) == 1:
            raise error
        return real(cfg_, family, store, fold, *a, **k)

    monkeypatch.setattr(fold_loop, "run_fold", run_fold)
    return calls


def test_resume_skips_completed_folds(tmp_path, monkeypatch):
    cfg = tiny_cfg(tmp_path)
    calls = fail_first_attempt(monkeypatch, "fold1", RuntimeError("simulated crash"))
    with pytest.raises(RuntimeError, match="simulated crash"):
        fold_loop.run_experiment(cfg)
    first = fold_loop.run_experiment(cfg)
    assert calls == ["fold0", "fold1", "fold1", "fold2"]
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name(EXPERIMENT)
    parents = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
    children = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parents[0].info.run_id}' and tags.`surgforce.kind` = 'fold'")
    assert sorted(c.info.status for c in children) == ["FAILED", "FINISHED", "FINISHED", "FINISHED"]
    assert first["n_test_recordings.mean"] > 0


def test_a_sigkilled_fold_run_is_marked_killed_and_the_resumed_metrics_have_the_uninterrupted_keys(tmp_path, monkeypatch):
    """A SIGKILL ends the process before it marks its runs: simulated by a crash in fold 1 whose run is
    left RUNNING (``Tracker.fail`` does nothing). The resumed experiment marks that run KILLED beside
    the one that completes the fold, and its metrics file has exactly the keys (and fold 0's values)
    of an uninterrupted run: not the training curves Lightning logged into fold 0's run."""
    from pipelines.tracking import Tracker

    def cfg_for(root):
        return tiny_cfg(root, "protocol.n_splits=2")

    whole = fold_loop.run_experiment(cfg_for(tmp_path / "whole"))
    calls = fail_first_attempt(monkeypatch, "fold1", KeyboardInterrupt("SIGKILL"))
    with monkeypatch.context() as m:
        m.setattr(Tracker, "fail", lambda self, run_id, stopped=None: None)   # a killed process marks nothing
        with pytest.raises(KeyboardInterrupt):
            fold_loop.run_experiment(cfg_for(tmp_path / "killed"))
    resumed = fold_loop.run_experiment(cfg_for(tmp_path / "killed"))
    assert calls == ["fold0", "fold1", "fold1"]
    assert sorted(resumed) == sorted(whole)
    files = {n: json.loads((tmp_path / n / "reports/metrics/tiny/tiny_two_stage.json").read_text()) for n in ("whole", "killed")}
    assert sorted(files["killed"]) == sorted(files["whole"])
    assert files["killed"]["rmse_ridge.mean"] == pytest.approx(files["whole"]["rmse_ridge.mean"], abs=1e-12)   # fold 1 refitted from its seed
    client = MlflowClient(f"sqlite:///{tmp_path}/killed/mlflow.db")
    exp = client.get_experiment_by_name(EXPERIMENT)
    (parent,) = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent'")
    folds = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{parent.info.run_id}' and tags.`surgforce.kind` = 'fold'")
    by_fold: dict[str, list[str]] = {}
    for f in folds:
        by_fold.setdefault(f.data.tags["surgforce.fold"], []).append(f.info.status)
    assert sorted(by_fold["fold0"]) == ["FINISHED"] and sorted(by_fold["fold1"]) == ["FINISHED", "KILLED"]
    assert not any(f.info.status == "RUNNING" for f in folds) and parent.info.status == "FINISHED"


def test_same_seed_same_metrics(tmp_path):
    def run(sub):
        return fold_loop.run_experiment(tiny_cfg(tmp_path / sub, "resume=false"))

    a, b = run("a"), run("b")
    for key in ("rmse_encoder.mean", "rmse_ridge.mean", "rmse_ridge.sd"):
        assert a[key] == b[key], key
    c = fold_loop.run_experiment(tiny_cfg(tmp_path / "c", "resume=false", "seed=1"))
    assert c["rmse_encoder.mean"] != a["rmse_encoder.mean"]   # the seed is what decides


def test_interrupted_fold_resumes_from_last_checkpoint(tmp_path, monkeypatch):
    import lightning as L

    from tests.tiny_family.models import TinyNet

    cfg = tiny_cfg(tmp_path)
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
    monkeypatch.setattr(TinyNet, "on_train_epoch_end", crash_after_first_epoch, raising=False)
    with pytest.raises(RuntimeError, match="power cut"):
        fold_loop.run_experiment(cfg)
    assert (tmp_path / "checkpoints/tiny/tiny_two_stage/fold0/encoder/last.ckpt").exists()
    fold_loop.run_experiment(cfg)
    fits = [c for c, e in seen if e == -1]
    assert fits[0] is None and fits[1].endswith("last.ckpt")


def test_an_interrupted_second_stage_resumes_with_the_first_loaded(tmp_path, monkeypatch, caplog):
    """A crash in a fold's second stage: the rerun loads the first stage's checkpoint (not refitted)
    and its metrics file equals an uninterrupted run's."""
    cfg = tiny_cfg(tmp_path / "crashed")
    monkeypatch.setenv("TINY_CRASH_STAGE", "ridge")
    with pytest.raises(RuntimeError, match="simulated crash in stage 'ridge'"):
        fold_loop.run_experiment(cfg)
    encoder = tmp_path / "crashed/checkpoints/tiny/tiny_two_stage/fold0/encoder/best.ckpt"
    assert encoder.exists() and not (tmp_path / "crashed/checkpoints/tiny/tiny_two_stage/fold0/ridge/best.joblib").exists()
    mtime = encoder.stat().st_mtime_ns
    monkeypatch.delenv("TINY_CRASH_STAGE")
    with caplog.at_level(logging.INFO):
        fold_loop.run_experiment(cfg)
    assert "(resumed)" in caplog.text and "stage already fitted" in caplog.text
    assert encoder.stat().st_mtime_ns == mtime   # loaded, not refitted
    fold_loop.run_experiment(tiny_cfg(tmp_path / "whole"))
    files = [json.loads((tmp_path / n / "reports/metrics/tiny/tiny_two_stage.json").read_text()) for n in ("crashed", "whole")]
    assert files[0] == files[1]


def test_a_fold_the_family_cannot_run_is_skipped_and_recorded(tmp_path, monkeypatch, caplog):
    """Family.skip_reason: the fold is recorded as skipped (run tag, skipped.txt), the others run; run
    again once the fold can run, it runs and its stale skip record is gone (the tables read it)."""
    import pandas as pd

    cfg = tiny_cfg(tmp_path)
    monkeypatch.setenv("TINY_SKIP_FOLD", "fold1")
    with caplog.at_level(logging.INFO):
        fold_loop.run_experiment(cfg)
    assert "fold fold1 skipped" in caplog.text
    assert "use tiny.input=false" in (tmp_path / "reports/tiny/tiny_two_stage/fold1/skipped.txt").read_text()
    assert not (tmp_path / "checkpoints/tiny/tiny_two_stage/fold1").exists()
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name(EXPERIMENT)
    runs = {r.data.tags["surgforce.fold"]: r for r in client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'fold'")}
    assert "needs an input" in runs["fold1"].data.tags["surgforce.skipped"] and runs["fold1"].info.status == "FINISHED"
    assert "rmse_ridge" not in runs["fold1"].data.metrics and "rmse_ridge" in runs["fold0"].data.metrics
    folds = pd.read_csv(tmp_path / "reports/tiny/tiny_two_stage/folds_table.csv")
    assert folds.loc[folds["fold"] == "fold1", "rmse_ridge"].isna().all()
    monkeypatch.delenv("TINY_SKIP_FOLD")
    fold_loop.run_experiment(cfg)
    assert not (tmp_path / "reports/tiny/tiny_two_stage/fold1/skipped.txt").exists()
    assert (tmp_path / "checkpoints/tiny/tiny_two_stage/fold1/ridge/best.joblib").exists()
