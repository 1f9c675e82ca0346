"""A family defined entirely under tests/ (tests/tiny_family: schema, simulator, datamodules,
models, adapter and configs) runs through train.py and evaluate.py end to end, with no file outside
tests/ naming it; its folds have two stages with their own checkpoints (the fold loop's resume and
skip behaviour on it, in process: tests/pipelines/test_fold_loop.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from sklearn.metrics import mean_squared_error

from tests.conftest import ROOT

pytestmark = pytest.mark.slow

TINY_CONF = ROOT / "tests" / "tiny_family" / "conf"


def run(script: str, args: list[str], root: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, script, f"hydra.searchpath=[file://{TINY_CONF}]", "dataset=tiny", f"paths.root={root}",
           f"tracking.uri=sqlite:///{root}/mlflow.db", f"hydra.run.dir={root}/outputs", *args]
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)


def train(root: Path) -> subprocess.CompletedProcess:
    return run("train.py", ["experiment=tiny_two_stage", "size=smoke", "trainer.enable_progress_bar=false"], root)


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    """One uninterrupted training run of the tiny experiment, shared by the tests that read it."""
    root = tmp_path_factory.mktemp("tiny")
    return root, train(root)


def test_no_file_outside_tests_names_the_tiny_family():
    tracked = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    offenders = [f for f in tracked if not f.startswith("tests/") and (ROOT / f).is_file() and f.endswith((".py", ".yaml"))
                 and "tiny_family" in (ROOT / f).read_text(errors="ignore")]
    assert offenders == []


def test_tiny_family_trains_in_two_stages_and_evaluates(trained):
    tmp_path, proc = trained
    assert proc.returncode == 0, proc.stderr[-4000:]
    metrics = json.loads((tmp_path / "reports/metrics/tiny/tiny_two_stage.json").read_text())
    assert {"rmse_encoder.mean", "rmse_ridge.mean"} <= set(metrics)
    for fold in ("fold0", "fold1", "fold2"):
        folder = tmp_path / "checkpoints/tiny/tiny_two_stage" / fold
        assert (folder / "encoder" / "best.ckpt").exists() and (folder / "encoder" / "stage.json").exists()
        assert (folder / "ridge" / "best.joblib").exists()
        # the fold's metric is the RMSE of its saved predictions (an independent computation)
        pred = pd.read_csv(tmp_path / "reports/tiny/tiny_two_stage" / fold / "predictions.csv")
        assert pred["y"].notna().all()
    # evaluate.py finds the family by name, with no studies file of its own
    proc = run("evaluate.py", ["mode=tables", "size=smoke"], tmp_path)
    assert proc.returncode == 0, proc.stderr[-4000:]
    table = pd.read_csv(tmp_path / "reports/tiny_tables/tiny_comparison.csv")
    assert table["experiment"].tolist() == ["tiny_two_stage"] and table["folds"].tolist() == [3]


def test_rmse_matches_sklearn_on_saved_predictions(trained):
    tmp_path, proc = trained
    assert proc.returncode == 0
    from mlflow.tracking import MlflowClient

    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-tiny")
    runs = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'fold'")
    assert len(runs) == 3
    for run in runs:
        pred = pd.read_csv(tmp_path / "reports/tiny/tiny_two_stage" / run.data.tags["surgforce.fold"] / "predictions.csv")
        assert run.data.metrics["rmse_ridge"] == pytest.approx(mean_squared_error(pred["y"], pred["pred"]) ** 0.5, rel=1e-5)
        # each stage's training curve is in the fold's run under the stage's prefix
        assert client.get_metric_history(run.info.run_id, "encoder-train_loss")


def test_sweep_objective_is_the_validation_value(trained):
    """What train.py returns to a sweeper is the validation RMSE (from the fold's validation
    recordings, recomputed here by scikit-learn from the saved validation predictions), not the
    test RMSE beside it; a test metric as objective is refused."""
    tmp_path, proc = trained
    assert proc.returncode == 0
    from hydra import compose, initialize_config_dir

    import train

    overrides = [f"hydra.searchpath=[file://{TINY_CONF}]", "dataset=tiny", f"paths.root={tmp_path}", f"tracking.uri=sqlite:///{tmp_path}/mlflow.db",
                 "experiment=tiny_two_stage", "size=smoke", "trainer.enable_progress_bar=false"]
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("train", overrides=overrides)
        bad = compose("train", overrides=overrides + ["optimize_metric=rmse_ridge.mean"])
    value = train.main.__wrapped__(cfg)  # resumes the finished run: every fold is read back from mlflow
    metrics = json.loads((tmp_path / "reports/metrics/tiny/tiny_two_stage.json").read_text())
    folds = json.loads((tmp_path / "reports/tiny/tiny_two_stage/folds.json").read_text())
    val_rmse, test_rmse = [], []
    for fold in folds:
        assert fold["val"] and not set(fold["val"]) & set(fold["test"])
        for split, out in (("validation/", val_rmse), ("", test_rmse)):
            pred = pd.read_csv(tmp_path / "reports/tiny/tiny_two_stage" / fold["name"] / split / "predictions.csv")
            out.append(mean_squared_error(pred["y"], pred["pred"]) ** 0.5)
    assert value == pytest.approx(sum(val_rmse) / len(val_rmse), rel=1e-5)
    assert value == pytest.approx(metrics["val/rmse_ridge.mean"], abs=1e-6)
    assert abs(value - metrics["rmse_ridge.mean"]) > 1e-3  # the two splits differ, and the sweeper got validation's
    assert metrics["rmse_ridge.mean"] == pytest.approx(sum(test_rmse) / len(test_rmse), abs=1e-6)
    with pytest.raises(SystemExit) as exc:  # a config error: its message, no traceback, status 1
        train.main.__wrapped__(bad)
    assert exc.value.code == 1
    with pytest.MonkeyPatch.context() as mp:  # Hydra's switch shows the located error with its traceback
        mp.setenv("HYDRA_FULL_ERROR", "1")
        with pytest.raises(ValueError, match="test metric.*optimize_metric=val/rmse_ridge.mean"):
            train.main.__wrapped__(bad)


def test_the_family_outside_the_repository_trains_evaluates_exports_and_benchmarks(tmp_path):
    """The tiny family copied out of the repository as a lab's own package ``tiny_family`` (its configs
    name it so): train.py, evaluate.py (tables, export) and ``benchmarks.run`` find everything through
    its dataset config and its adapter's manifest; no file of the repository names it."""
    import shutil

    lab = tmp_path / "lab"
    shutil.copytree(ROOT / "tests" / "tiny_family", lab / "tiny_family", ignore=shutil.ignore_patterns("__pycache__"))
    for yml in (lab / "tiny_family" / "conf").rglob("*.yaml"):
        yml.write_text(yml.read_text().replace("tests.tiny_family", "tiny_family"))
    conf, root = lab / "tiny_family" / "conf", tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=f"{ROOT}:{lab}")

    def go(args: list[str]) -> subprocess.CompletedProcess:
        proc = subprocess.run([sys.executable, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f"{args}\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
        return proc

    common = [f"hydra.searchpath=[file://{conf}]", "dataset=tiny", f"paths.root={root}", f"tracking.uri=sqlite:///{root}/mlflow.db",
              f"hydra.run.dir={root}/outputs", "size=smoke"]
    go(["train.py", *common, "experiment=tiny_two_stage", "trainer.enable_progress_bar=false"])
    go(["evaluate.py", *common, "mode=tables"])
    assert pd.read_csv(root / "reports/tiny_tables/tiny_comparison.csv")["folds"].tolist() == [3]
    ckpt = root / "checkpoints/tiny/tiny_two_stage/fold0/encoder/best.ckpt"
    go(["evaluate.py", *common, "mode=export", f"checkpoint.path={ckpt}"])
    manifest = json.loads((ckpt.parent / "export" / "encoder.json").read_text())
    assert manifest["family"] == "tiny" and max(manifest["parity_on_example"]["onnxruntime"].values()) < 1e-5
    bench = go(["-m", "benchmarks.run", "--quick", "--family", "tiny", "--conf", str(conf)])
    rows = [ln for ln in bench.stdout.splitlines()[1:] if ln.strip()]
    assert rows and all(ln.split()[0] == "tiny" for ln in rows), bench.stdout
    # without its config folder the runner does not know it, and says which it knows
    unknown = subprocess.run([sys.executable, "-m", "benchmarks.run", "--quick", "--family", "tiny"], cwd=ROOT, env=env, capture_output=True, text=True)
    assert unknown.returncode != 0 and "no benchmarks; choose from" in unknown.stderr


def test_the_tidy_results_table_is_what_mlflow_holds(trained):
    """``results_table``: one row per experiment x fold x metric, each value and artifact URI that of
    the fold's run as MlflowClient reads it (an independent query), folds in the order they ran."""
    tmp_path, proc = trained
    assert proc.returncode == 0
    from mlflow.tracking import MlflowClient
    from omegaconf import OmegaConf

    from pipelines.tracking import experiment_metrics, fold_metrics, fold_runs, results_table

    cfg = OmegaConf.create({"tracking": {"uri": f"sqlite:///{tmp_path}/mlflow.db", "experiment": "surgforce-tiny"},
                            "tables": {"experiments": ["tiny_two_stage"]}, "size": "smoke"})
    tidy = results_table(cfg)
    assert list(tidy.columns) == ["experiment", "fold", "metric", "value", "run_id", "parent_run_id", "size", "artifact_uri", "skipped"]
    client = MlflowClient(cfg.tracking.uri)
    exp = client.get_experiment_by_name("surgforce-tiny")
    (parent,) = set(tidy["parent_run_id"])   # the latest completed run of the experiment (a resumed run may add another)
    folds = client.search_runs([exp.experiment_id], f"tags.`surgforce.kind` = 'fold' and tags.`mlflow.parentRunId` = '{parent}'",
                               order_by=["attributes.start_time ASC"])
    folds = [r for r in folds if r.data.tags.get("surgforce.complete") == "1"]
    assert tidy["fold"].dropna().drop_duplicates().tolist() == [r.data.tags["surgforce.fold"] for r in folds]
    assert len(tidy) == sum(len(r.data.metrics) for r in folds) + len(client.get_run(parent).data.metrics)
    for run in folds:
        mine = tidy[tidy["run_id"] == run.info.run_id]
        assert dict(zip(mine["metric"], mine["value"], strict=True)) == pytest.approx(run.data.metrics)
        assert set(mine["artifact_uri"]) == {run.info.artifact_uri} and set(mine["size"]) == {"smoke"}
    # what a family's table builder reads of it: (fold, metrics) per fold, the fold runs' own metrics
    per_fold = fold_metrics(tidy, "tiny_two_stage")
    assert [f for f, _ in per_fold] == [r.data.tags["surgforce.fold"] for r in folds]
    for (_, metrics), run in zip(per_fold, folds, strict=True):
        assert metrics == pytest.approx(run.data.metrics)
    assert fold_metrics(tidy, "no_such_experiment") == []
    # the experiment's own metrics: the parent run's (the aggregates over folds)
    assert experiment_metrics(tidy, "tiny_two_stage") == pytest.approx(client.get_run(parent).data.metrics)
    assert fold_runs(tidy, "tiny_two_stage")["run_id"].tolist() == [r.info.run_id for r in folds]
    assert fold_runs(tidy, "tiny_two_stage")["skipped"].isna().all()
