"""Palpation reports (issue 11): pooled out-of-fold RMSE / R² beside the fold means, a note when a
fold's target variance is near zero, skipped variants recorded in the tables, and tables of any
completed experiment by name (``evaluate.py dataset=palpation mode=tables name=<experiment>``)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from sklearn.metrics import mean_squared_error, r2_score

from pipelines.families.palpation.adapter import cell_metrics, pooled_sums
from pipelines.families.palpation.tables import FoldRun, TableSettings, fold_table, local_runs, pooled, summary_table, variance_note, write_experiment_tables


def fold_predictions(rng, n: int, level: float, spread: float, noise: float) -> pd.DataFrame:
    """Test predictions of one fold: right-hand palpation of T120, y around ``level`` with ``spread``."""
    y = level + spread * rng.standard_normal(n)
    return pd.DataFrame({"recording_id": "r", "task": "right", "tissue": "T120", "operator": "O1",
                         "fz_true": y, "fz_pred": y + noise * rng.standard_normal(n) + 0.3})


def test_pooled_out_of_fold_matches_sklearn_and_flags_a_constant_fold():
    rng = np.random.default_rng(0)
    # fold 2 is nearly constant: its own R² is hugely negative, the mean over folds says nothing
    tables = {"f0": fold_predictions(rng, 50, 2.0, 1.0, 0.3), "f1": fold_predictions(rng, 60, 1.0, 1.2, 0.3),
              "f2": fold_predictions(rng, 40, 1.5, 0.01, 0.3)}
    runs = [FoldRun("M", f, {**cell_metrics(t, ["fz"]), **pooled_sums(t, ["fz"])}) for f, t in tables.items()]
    allt = pd.concat(tables.values())
    p = pooled(runs, "M", "fz")
    assert p.n == 150
    assert p.r2 == pytest.approx(r2_score(allt["fz_true"], allt["fz_pred"]), rel=1e-9)
    assert p.rmse == pytest.approx(np.sqrt(mean_squared_error(allt["fz_true"], allt["fz_pred"])), rel=1e-9)
    assert runs[2].metrics["r2_fz"] < -100 and p.r2 > 0.5 and p.low_variance_folds == ("f2",)
    cell = pooled(runs, "M", "fz.right.T120")
    assert cell.r2 == pytest.approx(p.r2) and cell.low_variance_folds == ("f2",)
    note = variance_note(runs)
    assert "Near-zero target variance" in note and "f2" in note and "f0" not in note
    summary, _ = summary_table(runs, ())
    assert summary.loc[0, "pooled R² / RMSE Fz"] == f"{p.r2:.3f} / {p.rmse:.3f} N"
    table = fold_table(runs, "M")
    r2_cell = table.loc[(table["task"] == "Right-hand palpation") & (table["model"] == "M"), "R² T120"].iloc[0]
    assert r2_cell.endswith(f"[{p.r2:.2f}]") and "±" in r2_cell
    healthy = [r for r in runs if r.fold != "f2"]
    assert variance_note(healthy) == ""


def test_skipped_variant_is_recorded_in_the_tables(tmp_path):
    rng = np.random.default_rng(1)
    runs = []
    for v, noise in (("all", 0.2), ("Mean", 1.0)):
        for f in ("fold0", "fold1"):
            t = fold_predictions(rng, 30, 1.0, 1.0, noise)
            name = f"{v}/{f}"
            (tmp_path / name).mkdir(parents=True)
            runs.append((name, {**cell_metrics(t, ["fz"]), **pooled_sums(t, ["fz"])}))
    for f in ("fold0", "fold1"):  # the fold loop wrote skipped.txt for the variant whose input is absent
        (tmp_path / f"no_modulus/{f}").mkdir(parents=True)
        (tmp_path / f"no_modulus/{f}/skipped.txt").write_text("the model needs IMU but ...: leave it out with model.inputs.imu=false\n")
        runs.append((f"no_modulus/{f}", {}))
    fold_runs = local_runs(runs, tmp_path)
    assert fold_runs[-1].skipped.endswith("model.inputs.imu=false")
    paths = write_experiment_tables("abl", fold_runs, tmp_path, TableSettings("all", "preregistered", ("Mean",)))
    table3 = (tmp_path / "table3_ablation.md").read_text()
    summary = (tmp_path / "table3_ablation_summary.md").read_text()
    assert not any(line.startswith("|") and "no_modulus" in line for line in table3.splitlines())  # no row, a footnote
    assert "Skipped (an input the variant needs is absent from the store): no_modulus" in table3
    assert "no_modulus (skipped)" in summary and "model.inputs.imu=false" in summary and len(paths) == 6
    assert "[" in table3  # pooled values beside the fold means


@pytest.mark.slow
def test_tables_for_a_custom_experiment_by_name(tmp_path):
    from pipelines.families.palpation.tables import palpation_tables_from_runs
    from pipelines.fold_loop import run_experiment
    from tests.conftest import compose_cfg, tmp_overrides
    from tests.datasets.palpation.test_palpation_kinematics import kinematics_store

    store = kinematics_store(tmp_path / "kin.h5", 2.0)
    common = [f"dataset.store={store}", "dataset.simulate_if_missing=false", *tmp_overrides(tmp_path)]
    run_experiment(compose_cfg("train", ["dataset=palpation", "model=palpation/visual_inertial", "protocol=kfold_balanced",
                                         "protocol.n_splits=2", "name=my_robot_lab", "model.estimator.kind=ridge_kinematics",
                                         "model.inputs.kinematics=true", "model.inputs.video=false", "model.inputs.imu=false",
                                         "trainer.enable_progress_bar=false", *common]))
    cfg = compose_cfg("evaluate", ["dataset=palpation", "mode=tables", "name=my_robot_lab", *common])
    paths = palpation_tables_from_runs(cfg)
    summary = (tmp_path / "reports/my_robot_lab/table2_architectures_summary.md").read_text()
    assert any(p.name == "table2_architectures_summary.md" for p in paths) and "my_robot_lab" in summary and "pooled R² / RMSE Fz" in summary
    with pytest.raises(ValueError, match="no completed experiment 'nope'.*my_robot_lab"):
        palpation_tables_from_runs(compose_cfg("evaluate", ["dataset=palpation", "mode=tables", "name=nope", *common]))


def test_per_cell_tables_take_the_datas_own_task_and_tissue_labels():
    """An imported set's labels (task 'squeeze', tissues 'porcine' and 'silicone'): the table's rows and
    columns are those, not the simulator's names, and each cell is the fold's RMSE of its samples."""
    rng = np.random.default_rng(3)
    runs = []
    for f in ("f0", "f1"):
        t = pd.concat([fold_predictions(rng, 30, 1.0, 1.0, 0.2).assign(task="squeeze", tissue=tissue) for tissue in ("silicone", "porcine")])
        runs.append(FoldRun("M", f, {**cell_metrics(t, ["fz"]), **pooled_sums(t, ["fz"])}))
    table = fold_table(runs, "M")
    assert list(table["task"]) == ["squeeze"]
    assert [c for c in table.columns if c.startswith("RMSE")] == ["RMSE porcine", "RMSE silicone"]
    assert "R² porcine" in table.columns and not any("T120" in c for c in table.columns)
    vals = [r.metrics["rmse_fz.squeeze.porcine"] for r in runs]
    assert table.loc[0, "RMSE porcine"].startswith(f"{np.mean(vals):.2f} ± {np.std(vals, ddof=1):.2f}")
