"""The blind figure: an experiment's RMSE / Max-AE on its original test set beside the same
experiment run once more on a fresh test set (``experiment=suture_table1_blind``: new test
sequences drawn after the method was fixed, training and validation sequences unchanged), from the
completed mlflow runs. The validation RMSE of both runs is shown too: equal, it shows that the same
models were scored (nothing was refitted or reselected for the blind set)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from core.errors import MissingRunError
from pipelines.families.suture.metrics import LABELS
from pipelines.families.suture.tables import pooled
from pipelines.tables import write_table
from pipelines.tracking import ExperimentRuns, completed_children, fold_metrics, latest_parent_runs, results_table, tracker_from_config

log = logging.getLogger(__name__)

DEFAULT_PAIR = {"original": "suture_table1", "blind": "suture_table1_blind"}


def blind_table(original: list[dict[str, float]], blind: list[dict[str, float]]) -> pd.DataFrame:
    """One row per method present in both: test RMSE / Max-AE (pooled over the folds' test frames)
    of the original and the blind test set, their difference, and each run's validation RMSE."""
    rows = []
    for m in LABELS:
        if not (any(f"rmse_{m}" in f for f in original) and any(f"rmse_{m}" in f for f in blind)):
            continue
        ro, rb = pooled(original, "rmse", m), pooled(blind, "rmse", m)
        vo = float(np.mean([f[f"val/rmse_{m}"] for f in original if f"val/rmse_{m}" in f] or [np.nan]))
        vb = float(np.mean([f[f"val/rmse_{m}"] for f in blind if f"val/rmse_{m}" in f] or [np.nan]))
        rows.append({"Model": LABELS[m], "RMSE original test (N)": round(ro, 4), "RMSE blind test (N)": round(rb, 4),
                     "blind - original (N)": round(rb - ro, 4), "Max-AE original (N)": round(pooled(original, "maxae", m), 4),
                     "Max-AE blind (N)": round(pooled(blind, "maxae", m), 4), "val RMSE original (N)": round(vo, 4),
                     "val RMSE blind run (N)": round(vb, 4)})
    return pd.DataFrame(rows)


def suture_blind_report(cfg) -> list[Path]:
    """``evaluate.py dataset=suture mode=blind`` (``+blind.original=<exp> +blind.blind=<exp>`` to
    pair others): the blind-vs-original table in ``<report_dir>/blind_vs_original.*``."""
    pair = {**DEFAULT_PAIR, **dict(cfg.get("blind") or {})}
    tracker = tracker_from_config(cfg)
    parents = latest_parent_runs(tracker, [pair["original"], pair["blind"]])
    missing = [n for n in (pair["original"], pair["blind"]) if n not in parents]
    if missing:
        raise MissingRunError(f"no completed run of {missing} in mlflow experiment '{cfg.tracking.experiment}' at {cfg.tracking.uri}; "
                              f"run python train.py experiment=<name> for each first")
    names = list(dict.fromkeys((pair["original"], pair["blind"])))
    tidy = results_table(cfg, [ExperimentRuns(n, parents[n], completed_children(tracker, parents[n].info.run_id)) for n in names])
    original, blind = ([m for _, m in fold_metrics(tidy, pair[k])] for k in ("original", "blind"))
    df = blind_table(original, blind)
    same_val = bool(len(df)) and np.allclose(df["val RMSE original (N)"], df["val RMSE blind run (N)"], equal_nan=True)
    note = (f"{pair['blind']}: the test sequences drawn afresh (dataset.simulate.test_seed), everything else as {pair['original']}; "
            f"run once. Pooled over all test frames. Validation RMSE "
            + ("equal in both runs: the same fitted models were scored." if same_val else
               "DIFFERS between the runs: the models were not the same (different training data, config or seeds)."))
    paths = write_table(df, Path(cfg.paths.report_dir) / "blind_vs_original", title=f"Blind test set: {pair['blind']} vs {pair['original']}",
                        footnote=note)
    log.info("blind table written to %s", paths[0])
    return paths
