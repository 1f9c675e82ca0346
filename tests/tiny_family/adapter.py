"""The tiny family's adapter: two stages per fold, RMSE of both, a table from mlflow."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig

from datasets.store.reader import RecordingStore
from pipelines.families.base import Family, FoldEvaluation
from pipelines.protocols import Fold
from pipelines.stages import Stage, StageOutputs
from pipelines.tables import mean_sd, write_table
from pipelines.tracking import results_table

from .data import EncodedData, TinyDataModule


def rmse(pred: np.ndarray, y: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(pred) - np.asarray(y)) ** 2)))


def _cat(preds: list[dict[str, Any]], key: str) -> np.ndarray:
    return np.concatenate([p[key].numpy() if isinstance(p[key], torch.Tensor) else np.asarray(p[key]) for p in preds])


class TinyFamily(Family):
    name = "tiny"
    main_metrics = ("rmse_encoder", "rmse_ridge")
    exporter = f"{__package__}.export"      # the manifest names modules relative to wherever the package lives
    benchmarks = f"{__package__}.bench"

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> TinyDataModule:
        return TinyDataModule(store, fold.train, fold.val, fold.test, int(cfg.dataset.loader.batch_size))

    def skip_reason(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> str | None:
        """TINY_SKIP_FOLD=<fold name>: that fold cannot run (a test of the fold loop's skipping)."""
        if os.environ.get("TINY_SKIP_FOLD") == fold.name:
            return f"fold {fold.name} needs an input this store lacks (use tiny.input=false)"
        return None

    def stages(self, cfg: DictConfig, dm: TinyDataModule) -> list[Stage]:
        return [
            Stage("encoder", lambda fitted: instantiate(cfg.model.encoder)),
            Stage("ridge", lambda fitted: instantiate(cfg.model.ridge), datamodule=lambda fitted: EncodedData(dm, fitted["encoder"])),
        ]

    def evaluate_fold(self, cfg: DictConfig, dm: Any, outputs: StageOutputs, out_dir: Path) -> FoldEvaluation:
        metrics = {f"rmse_{name}": rmse(_cat(p, "pred"), _cat(p, "y")) for name, p in outputs.predictions.items()}
        ridge = outputs.predictions["ridge"]
        return FoldEvaluation(metrics, {"predictions": pd.DataFrame({"y": _cat(ridge, "y"), "pred": _cat(ridge, "pred")})})

    @property
    def reports(self) -> dict[str, Callable[[DictConfig], Any]]:
        return {"tables": tables_from_runs}


def tables_from_runs(cfg: DictConfig) -> pd.DataFrame:
    """RMSE of both stages per experiment (mean ± SD over folds), from the tidy results table
    (``pipelines.tracking.results_table``: experiment x fold x metric of the completed runs)."""
    tidy = results_table(cfg)
    tidy = tidy[tidy["fold"].notna()]   # the folds' rows (the experiments' own aggregates have fold None)
    rows = []
    for name, runs in tidy.groupby("experiment", sort=True):
        row = {"experiment": name, "folds": runs["fold"].nunique()}
        for key in TinyFamily.main_metrics:
            vals = runs.loc[runs["metric"] == key, "value"].to_numpy()
            row[key] = mean_sd(float(vals.mean()), float(vals.std(ddof=1)) if len(vals) > 1 else None, 4)
        rows.append(row)
    df = pd.DataFrame(rows)
    write_table(df, Path(cfg.paths.report_dir) / "tiny_comparison", title="tiny family: RMSE per stage")
    return df


FAMILY = TinyFamily
