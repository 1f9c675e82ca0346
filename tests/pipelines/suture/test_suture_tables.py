"""Honest selection and pooling in the suture tables: the best row and the strongest baseline are
chosen on validation RMSE (a method that is better on the test views but worse on validation is
not chosen), and pooled RMSE / Max-AE over all folds' test frames equal a direct computation on the
concatenated predictions (numpy), beside the fold means."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pipelines.families.suture.metrics import method_metrics, pooled_rmse
from pipelines.families.suture.tables import pooled, strongest_baseline, table1, table2


def _metrics(test: dict[str, float], val: dict[str, float]) -> dict[str, float]:
    m = {}
    for meth, r in test.items():
        m[f"rmse_{meth}"], m[f"maxae_{meth}"], m[f"rmse_{meth}.v90"] = r, 2 * r, r
    m.update({f"val/rmse_{meth}": v for meth, v in val.items()})
    return m


def test_selection_is_on_validation_not_test():
    # ridge is better on test (0.20 < 0.30) but worse on validation (0.50 > 0.40): mean is the strongest baseline;
    # comparison3 is best on test, the proposed network on validation: the proposed row is marked
    f = _metrics({"proposed": 0.25, "comparison3": 0.10, "mean": 0.30, "ridge_position": 0.20},
                 {"proposed": 0.15, "comparison3": 0.35, "mean": 0.40, "ridge_position": 0.50})
    assert strongest_baseline([f]) == "mean"
    df, verdict = table2([f], [90])
    rows = df[df[""] == "RMSE"].set_index("Model")
    assert rows.loc["Proposed network", "best"] == "◀ best" and rows.loc["Comparison network 3 (image only, small CNN)", "best"] == ""
    assert "margin over mean (RMSE)" in df.columns and "chosen on the validation RMSE" in verdict
    assert rows.loc["Proposed network", "val RMSE (selection)"] == "0.1500"
    _, note = table1([{**f, "maxae_proposed": 0.5}])
    assert "mean" in note and "chosen on the validation RMSE" in note


def test_without_validation_metrics_nothing_is_selected():
    f = {k: v for k, v in _metrics({"proposed": 0.25, "mean": 0.30, "ridge_position": 0.20}, {}).items()}
    assert strongest_baseline([f]) is None
    df, verdict = table2([f], [90])
    assert (df["best"] == "").all() and "No best row" in verdict
    _, note = table1([f])
    assert "none selected" in note


def _fold(rng: np.random.Generator, views: list[int], n: int) -> pd.DataFrame:
    rows = []
    for v in views:
        for skin in ("Skin1", "Skin2"):
            y = rng.uniform(0, 3, n)
            rows.append(pd.DataFrame({"view_deg": v, "skin": skin, "condition": 1, "force_true": y,
                                      "pred_proposed": y + rng.normal(0, 0.1 * (1 + views.index(v)), n)}))
    return pd.concat(rows, ignore_index=True)


def test_pooled_rmse_and_maxae_equal_the_concatenated_predictions():
    rng = np.random.default_rng(3)
    tables = [_fold(rng, [90, 30], 7), _fold(rng, [65], 19), _fold(rng, [55, 40, 35], 4)]  # unequal fold sizes
    folds = [method_metrics(t, ["proposed"], [75, 60, 45]) for t in tables]
    allp = pd.concat(tables, ignore_index=True)
    err = (allp["pred_proposed"] - allp["force_true"]).to_numpy()
    assert pooled(folds, "rmse", "proposed") == pytest.approx(np.sqrt(np.mean(err**2)), rel=1e-12)
    assert pooled(folds, "maxae", "proposed") == pytest.approx(np.abs(err).max())
    s1 = allp["skin"] == "Skin1"
    assert pooled(folds, "rmse", "proposed", ".Skin1.c1") == pytest.approx(np.sqrt(np.mean(err[s1] ** 2)), rel=1e-12)
    # the pooled RMSE differs from the fold mean when folds differ in size
    assert abs(pooled(folds, "rmse", "proposed") - np.mean([f["rmse_proposed"] for f in folds])) > 1e-3
    t1, _ = table1(folds)
    assert t1.iloc[-1]["RMSE pooled (N)"] == f"{np.sqrt(np.mean(err**2)):.4f}"
    t2, _ = table2(folds, [90, 65])
    assert t2.iloc[1]["All views (pooled)"] == f"{np.abs(err).max():.4f}"
    # a fold without its frame count cannot be pooled honestly
    del folds[1]["n_frames"]
    assert np.isnan(pooled(folds, "rmse", "proposed"))
    assert pooled_rmse([1.0, 3.0], [1, 3]) == pytest.approx(np.sqrt((1 + 27) / 4))


def test_blind_table_sets_the_fresh_test_set_beside_the_original():
    from pipelines.families.suture.blind import blind_table

    def fold(r, n, val):
        return {"rmse_proposed": r, "maxae_proposed": 3 * r, "n_frames": n, "val/rmse_proposed": val, "rmse_mean": 0.5, "n_frames.v90": n}

    original, blind = [fold(0.2, 100, 0.15)], [fold(0.3, 300, 0.15)]
    df = blind_table(original, blind).set_index("Model")
    row = df.loc["Proposed network"]
    assert row["RMSE original test (N)"] == 0.2 and row["RMSE blind test (N)"] == 0.3 and row["blind - original (N)"] == pytest.approx(0.1)
    assert row["Max-AE blind (N)"] == pytest.approx(0.9) and row["val RMSE original (N)"] == row["val RMSE blind run (N)"] == 0.15
    assert list(df.index) == ["Proposed network", "Training-mean force (baseline)"]
