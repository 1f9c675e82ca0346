"""The palpation family's entry: store (simulate / open), fold data with the variant's inputs, the
visual-inertial network, RMSE / R² per task and tissue, Fig. 4 / 5 style plots."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig
from sklearn.metrics import r2_score

from datasets.palpation.datamodule import PalpationDataModule, missing_input
from datasets.store.reader import RecordingStore
from models.backbones import weights_source
from models.palpation.baselines import PalpationBaseline
from models.palpation.module import PalpationModule
from pipelines.families.base import Family, FoldEvaluation
from pipelines.families.palpation.plots import plot_force_crops
from pipelines.families.palpation.tables import TableSettings, local_runs, palpation_tables_from_runs, write_experiment_tables
from pipelines.protocols import Fold


def rmse(y: np.ndarray, p: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(y) - np.asarray(p)) ** 2)))


def cell_metrics(table: pd.DataFrame, axes: list[str]) -> dict[str, float]:
    """RMSE and R² of each output axis, overall and per (task, tissue) over the samples of the cell."""
    out: dict[str, float] = {}
    for a in axes:
        y, p = table[f"{a}_true"].to_numpy(), table[f"{a}_pred"].to_numpy()
        out[f"rmse_{a}"], out[f"r2_{a}"] = rmse(y, p), float(r2_score(y, p))
        for (task, tissue), g in table.groupby(["task", "tissue"]):
            yt, pt = g[f"{a}_true"].to_numpy(), g[f"{a}_pred"].to_numpy()
            out[f"rmse_{a}.{task}.{tissue}"] = rmse(yt, pt)
            if len(yt) > 1 and np.var(yt) > 0:
                out[f"r2_{a}.{task}.{tissue}"] = float(r2_score(yt, pt))
    return out


POOL_STATS = ("n", "y", "yy", "se")   # sums over a fold's test samples: count, y, y², squared error


def pooled_sums(table: pd.DataFrame, axes: list[str]) -> dict[str, float]:
    """Per output axis, overall and per (task, tissue): the sums ``sum_<stat>_<axis>[.<task>.<tissue>]``
    (n, Σy, Σy² in N², Σ(y - ŷ)² in N²) over the fold's test samples, from which the tables pool every
    fold's out-of-fold predictions (RMSE and R² of all test predictions together) and see a fold
    whose target variance is near zero."""
    out: dict[str, float] = {}

    def add(g: pd.DataFrame, a: str, suffix: str) -> None:
        y, p = g[f"{a}_true"].to_numpy(dtype=float), g[f"{a}_pred"].to_numpy(dtype=float)
        for stat, v in zip(POOL_STATS, (len(y), y.sum(), (y**2).sum(), ((y - p) ** 2).sum()), strict=True):
            out[f"sum_{stat}_{a}{suffix}"] = float(v)

    for a in axes:
        add(table, a, "")
        for (task, tissue), g in table.groupby(["task", "tissue"]):
            add(g, a, f".{task}.{tissue}")
    return out


def recording_metrics(table: pd.DataFrame, axes: list[str]) -> pd.DataFrame:
    rows = []
    for rid, g in table.groupby("recording_id"):
        for a in axes:
            y, p = g[f"{a}_true"].to_numpy(), g[f"{a}_pred"].to_numpy()
            rows.append({"recording_id": rid, "task": g["task"].iloc[0], "tissue": g["tissue"].iloc[0], "operator": g["operator"].iloc[0],
                         "axis": a, "rmse": rmse(y, p), "r2": float(r2_score(y, p)) if np.var(y) > 0 else float("nan")})
    return pd.DataFrame(rows)


class PalpationFamily(Family):
    """What the fold loop and evaluate.py need of the palpation family."""

    name = "palpation"
    exporter = "pipelines.families.palpation.export"
    benchmarks = "benchmarks.palpation"
    main_metrics = ("rmse_fz", "r2_fz", "rmse_fx", "r2_fx", "rmse_fy", "r2_fy")

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> PalpationDataModule:
        return instantiate(cfg.datamodule)(store, list(fold.train), list(fold.val), list(fold.test))

    def skip_reason(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> str | None:
        """Why this variant cannot run on ``fold`` (an input it needs is absent from a recording, with
        the override that leaves it out), or None. A fold loop records such a variant as skipped."""
        err = missing_input(store, [*fold.train, *fold.val, *fold.test], instantiate(cfg.datamodule.inputs))
        return None if err is None else str(err)

    def build_module(self, cfg: DictConfig, dm: PalpationDataModule) -> PalpationModule | PalpationBaseline:
        """The network, or the trivial baseline ``model.estimator.kind`` (a FoldEstimator)."""
        m = cfg.model
        est = m.get("estimator")
        if est is not None and est.get("kind"):
            return instantiate(est)
        finetune = None
        if dm.finetune:
            finetune = {"backbone": str(m.backbone), "input_size": int(m.input_size), "lr": float(m.finetune.lr),
                        "chunk": int(m.finetune.chunk), "checkpointing": bool(m.finetune.checkpointing)}
        module = instantiate(cfg.model.module, video_dim=dm.video_dim, imu_dim=dm.imu_dim, kin_dim=dm.kin_dim,
                             use_modulus=dm.inputs.modulus, n_out=len(m.outputs),
                             info={"backbone": str(m.backbone), "weights": str(m.weights),
                                   "weights_source": weights_source(str(m.backbone), str(m.weights)), "outputs": list(m.outputs), "rate_hz": dm.spec.rate_hz},
                             finetune=finetune)
        module.set_normalizer(dm.stats)
        if finetune and str(m.weights) != "none":
            # "none" is the same seeded random initialisation the module was built with; other
            # weights come from the feature cache's backbone (loaded once, from the hub or a file)
            module.load_backbone(dm.cache.backbone())
        return module

    def evaluate(self, cfg: DictConfig, dm: PalpationDataModule, preds: list, out_dir: Path) -> FoldEvaluation:
        axes = list(cfg.model.outputs)
        man = dm.store.manifest.set_index("recording_id")
        all_ids = dm.all_ids
        rows = []
        for p in preds:
            pred, y, mask, rec = (p[k].cpu().numpy() if isinstance(p[k], torch.Tensor) else p[k] for k in ("pred", "y", "mask", "rec"))
            for b in range(len(rec)):
                rid = all_ids[int(rec[b])]
                n = int(mask[b].sum())
                frame = {"recording_id": rid, "step": np.arange(n), "t_s": np.arange(n) / dm.spec.rate_hz}
                for j, a in enumerate(axes):
                    frame[f"{a}_true"], frame[f"{a}_pred"] = y[b, :n, j], pred[b, :n, j]
                f = pd.DataFrame(frame)
                for col in ("task", "tissue", "operator"):
                    f[col] = man.loc[rid, col]
                rows.append(f)
        table = pd.concat(rows, ignore_index=True)
        metrics = {**cell_metrics(table, axes), **pooled_sums(table, axes)}
        out_dir.mkdir(parents=True, exist_ok=True)
        plots = []
        shown = [g["recording_id"].iloc[0] for _, g in table.groupby("task")][: int(cfg.evaluation.n_plots)]
        if shown:
            plots.append(plot_force_crops(table, shown, axes, float(cfg.dataset.plots.crop_s), out_dir / "force_crops.png",
                                          title=f"{cfg.name}: {out_dir}"))
        return FoldEvaluation(metrics, {"predictions": table, "recording_metrics": recording_metrics(table, axes)}, plots)

    def experiment_tables(self, cfg: DictConfig, folds: list[tuple[str, dict[str, float]]], out_dir: Path) -> list[Path]:
        from omegaconf import OmegaConf

        settings = TableSettings.from_config(OmegaConf.to_container(cfg, resolve=True))
        return write_experiment_tables(str(cfg.name), local_runs(folds, out_dir), out_dir, settings)

    @property
    def reports(self) -> dict[str, Callable[[DictConfig], Any]]:
        return {"tables": palpation_tables_from_runs}


FAMILY = PalpationFamily
