"""Data-scaling study: nested training subsets that leave validation and test alone, and the study
table / figure read from planted run folders (means and SDs against numpy, the crossing sentence)."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from pipelines.data_scaling import crossing_note, run_name, scaling_frame, train_commands, write_study
from pipelines.protocols import Fold, build_folds, subsample_training


def _manifest(n: int = 40) -> pd.DataFrame:
    return pd.DataFrame({"recording_id": [f"r{i:02d}" for i in range(n)], "trial": [f"t{i}" for i in range(n)]})


def test_training_subsets_are_nested_and_leave_validation_and_test_alone():
    fold = Fold("v/fold0", tuple(f"r{i:02d}" for i in range(20)), ("va",), ("te",), variant="v")
    quarter, half, full = (subsample_training(fold, f, seed=3) for f in (0.25, 0.5, 1.0))
    assert len(quarter.train) == 5 and len(half.train) == 10 and full.train == fold.train
    assert set(quarter.train) <= set(half.train) <= set(full.train)
    assert quarter.val == fold.val and quarter.test == fold.test and quarter.variant == "v"
    other_variant = subsample_training(Fold("w/fold0", fold.train, fold.val, fold.test, variant="w"), 0.25, seed=3)
    assert other_variant.train == quarter.train          # every variant of a table gets the same subset
    assert subsample_training(fold, 0.25, seed=4).train != quarter.train
    assert len(subsample_training(fold, 0.01, seed=3).train) == 1
    with pytest.raises(ValueError, match="train_fraction"):
        subsample_training(fold, 0.0, seed=3)


def test_build_folds_applies_the_train_fraction_to_every_fold():
    proto = {"name": "group_kfold", "group_col": "trial", "n_splits": 4, "val_fraction": 0.0}
    full = build_folds(_manifest(), proto, seed=0)
    half = build_folds(_manifest(), {**proto, "train_fraction": 0.5}, seed=0)
    for a, b in zip(full, half, strict=True):
        assert a.test == b.test and a.val == b.val
        assert set(b.train) < set(a.train) and len(b.train) == int(np.ceil(len(a.train) / 2))


def _plant(runs, spec, values):
    """values: fraction -> row label -> per-fold values."""
    for f, rows in values.items():
        folder = runs / run_name(spec["experiment"], f) / "reports"
        folder.mkdir(parents=True)
        recs = []
        for label, vals in rows.items():
            prefix = spec["rows"][label]["fold_prefix"]
            recs += [{"fold": f"{prefix}fold{i}", "r2": v} for i, v in enumerate(vals)]
        recs += [{"fold": "mean", "r2": 0.0}]
        pd.DataFrame(recs).to_csv(folder / "folds_table.csv", index=False)


def test_the_study_table_gives_the_fold_mean_and_sd_of_each_row_and_share(tmp_path):
    spec = {"experiment": "exp", "fractions": [0.25, 0.5, 1.0], "metric": {"name": "R²", "higher_is_better": True},
            "rows": {"model": {"column": "r2", "fold_prefix": "M/"}, "baseline": {"column": "r2", "fold_prefix": "B/"}}}
    values = {0.25: {"model": [0.1, 0.2, 0.0], "baseline": [0.3, 0.35, 0.4]},
              0.5: {"model": [0.3, 0.4, 0.35], "baseline": [0.36, 0.37, 0.38]},
              1.0: {"model": [0.5, 0.6, 0.55], "baseline": [0.4, 0.41, 0.39]}}
    _plant(tmp_path / "runs", spec, values)
    df = scaling_frame(spec, tmp_path / "runs")
    for f, rows in values.items():
        for label, vals in rows.items():
            r = df[(df["row"] == label) & (df["fraction"] == f)].iloc[0]
            assert r["mean"] == pytest.approx(np.mean(vals)) and r["sd"] == pytest.approx(np.std(vals, ddof=1)) and r["n"] == 3
    assert crossing_note(df, "model", "baseline", True) == "model beats baseline from 100 % of the training recordings on."
    assert crossing_note(df, "model", "baseline", False) == "model beats baseline at 25 %, 50 % of the training recordings but not at 100 %."
    assert crossing_note(df, "baseline", "model", True) == "baseline beats model at 25 %, 50 % of the training recordings but not at 100 %."
    paths = write_study(spec, tmp_path / "runs", tmp_path / "out")
    assert (tmp_path / "out" / "data_scaling.png").stat().st_size > 0
    assert "100 %" in (tmp_path / "out" / "data_scaling.md").read_text()
    assert len(paths) == 5


def test_rows_can_spread_over_metric_keys(tmp_path):
    spec = {"experiment": "exp", "fractions": [1.0], "metric": {"name": "RMSE", "higher_is_better": False},
            "rows": {"model": {"column": "rmse", "keys": "rmse_m.v*.mean"}}}
    folder = tmp_path / "runs" / "exp_frac100" / "reports"
    folder.mkdir(parents=True)
    (folder / "metrics.json").write_text(json.dumps({"rmse_m.v30.mean": 1.0, "rmse_m.v40.mean": 3.0, "rmse_m.mean": 2.0, "other.v30.mean": 9}))
    df = scaling_frame(spec, tmp_path / "runs")
    assert df.iloc[0]["mean"] == pytest.approx(2.0) and df.iloc[0]["n"] == 2


def test_train_commands_name_each_share_and_keep_its_files_apart(tmp_path):
    spec = {"experiment": "palpation_table2", "fractions": [0.25, 1.0], "overrides": ["~protocol.variants.Mean"]}
    cmds = train_commands(spec, "default", tmp_path, [])
    assert "name=palpation_table2_frac25" in cmds[0] and "+protocol.train_fraction=0.25" in cmds[0]
    assert f"paths.report_dir={tmp_path / 'palpation_table2_frac100' / 'reports'}" in cmds[1]
    assert cmds[0][-1] == "~protocol.variants.Mean"
