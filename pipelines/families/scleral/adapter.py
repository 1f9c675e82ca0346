"""The scleral family's entry: store (simulate / open), DataModule, warning module, evaluation."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from datasets.scleral.datamodule import FEATURES, ScleralWarningDataModule, WarningTaskSpec, ms_to_samples
from datasets.store.reader import RecordingStore
from datasets.store.writer import atomic_write_text
from models.scleral.warning_module import WarningModule
from pipelines.families.base import Family
from pipelines.families.scleral.evaluation import collect_predictions, evaluate_predictions
from pipelines.families.scleral.plots import plot_warning_timeline
from pipelines.families.scleral.reports import evaluate_checkpoint, replay_study, tables_from_runs
from pipelines.metrics.warning import unsafe_events
from pipelines.protocols import Fold


def build_module(cfg: DictConfig, spec: WarningTaskSpec) -> WarningModule:
    """The configured network inside a ``WarningModule``; task-derived sizes are injected."""
    net_kwargs = OmegaConf.to_container(cfg.model.net_kwargs, resolve=True) if cfg.model.get("net_kwargs") else {}
    net_kwargs.update(
        horizon_samples=spec.horizon, sample_rate_hz=spec.sample_rate_hz, step_s=spec.history.stride / spec.sample_rate_hz,
        threshold_mN=net_kwargs.get("threshold_mN", spec.threshold_mN), fraction=net_kwargs.get("fraction", spec.fraction),
    )
    return instantiate(cfg.model.module, net_kwargs=net_kwargs, n_features=len(FEATURES), task=spec.as_dict())


class ScleralFamily(Family):
    """What the fold loop and evaluate.py need of the scleral family."""

    name = "scleral"
    main_metrics = ("beta", "warning_time_median_s", "false_alarms_per_min", "precision", "recall", "f1", "auroc", "alpha", "n_events")

    def task_spec(self, cfg: DictConfig) -> WarningTaskSpec:
        return WarningTaskSpec.from_config(cfg.dataset)

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> ScleralWarningDataModule:
        return instantiate(cfg.datamodule)(store, list(fold.train), list(fold.val), list(fold.test), self.task_spec(cfg))

    def build_module(self, cfg: DictConfig, dm: ScleralWarningDataModule) -> WarningModule:
        module = build_module(cfg, dm.spec)
        if dm.mean is not None:
            module.set_normalizer(dm.mean, dm.std)
        return module

    def evaluate(self, cfg: DictConfig, dm: ScleralWarningDataModule, preds: list, out_dir: Path) -> tuple[dict[str, float], list[Path]]:
        spec = dm.spec
        rec_ids = dm.ids["test"]
        table = collect_predictions(preds, rec_ids)
        mags = {rid: dm.magnitude(rid) for rid in rec_ids}
        merge_gap = ms_to_samples(cfg.dataset.events.merge_gap_ms, spec.sample_rate_hz)
        metrics, streams = evaluate_predictions(table, mags, spec, merge_gap, dm.store.manifest)
        out_dir.mkdir(parents=True, exist_ok=True)
        pred_path = out_dir / "predictions.csv"
        atomic_write_text(pred_path, table.to_csv(index=False))
        artifacts = [pred_path]
        for rid in rec_ids[: int(cfg.evaluation.n_plots)]:
            s = streams[rid]
            t = np.arange(s["lo"], s["hi"]) / spec.sample_rate_hz
            events = unsafe_events(s["magnitude"], spec.threshold_mN, merge_gap)
            artifacts.append(
                plot_warning_timeline(
                    t, s["magnitude"], s["warning"], spec.threshold_mN, events, out_dir / f"timeline_{rid}.png",
                    title=f"{cfg.name}: {rid}", prob=s["prob"],
                )
            )
        return metrics, artifacts

    @property
    def reports(self) -> dict[str, Callable[[DictConfig], Any]]:
        return {"tables": tables_from_runs, "replay": replay_study, "checkpoint": evaluate_checkpoint}


FAMILY = ScleralFamily
