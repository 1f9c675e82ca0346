"""The scleral family's entry: store (simulate / open), DataModule, warning module, evaluation."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec
from datasets.store.reader import RecordingStore
from models.scleral.warning_module import WarningModule
from pipelines.families.base import Family, FoldEvaluation
from pipelines.families.scleral.evaluation import EventScoring, collect_predictions, evaluate_predictions
from pipelines.families.scleral.plots import plot_warning_timeline
from pipelines.families.scleral.reports import evaluate_checkpoint, replay_study, tables_from_runs
from pipelines.families.scleral.tuning import tune_on_validation
from pipelines.metrics.warning import unsafe_events
from pipelines.protocols import Fold
from pipelines.stages import StageOutputs


def net_kwargs_of(cfg: DictConfig, spec: WarningTaskSpec) -> dict[str, Any]:
    """The configured net arguments with the task-derived sizes injected."""
    net_kwargs = OmegaConf.to_container(cfg.model.net_kwargs, resolve=True) if cfg.model.get("net_kwargs") else {}
    net_kwargs.update(
        horizon_samples=spec.horizon, sample_rate_hz=spec.sample_rate_hz, step_s=spec.history.stride / spec.sample_rate_hz,
        threshold_mN=net_kwargs.get("threshold_mN", spec.threshold_mN), fraction=net_kwargs.get("fraction", spec.fraction),
    )
    return net_kwargs


def build_module(cfg: DictConfig, spec: WarningTaskSpec, net_kwargs: dict[str, Any] | None = None) -> WarningModule:
    """The configured network inside a ``WarningModule`` (``net_kwargs``: default the configured ones)."""
    kwargs = net_kwargs_of(cfg, spec) if net_kwargs is None else net_kwargs
    return instantiate(cfg.model.module, net_kwargs=kwargs, n_features=spec.n_features, task=spec.as_dict())


class ScleralFamily(Family):
    """What the fold loop and evaluate.py need of the scleral family."""

    name = "scleral"
    exporter = "pipelines.families.scleral.export"
    benchmarks = "benchmarks.scleral"
    main_metrics = ("beta", "beta_react", "warning_time_median_s", "false_alarms_per_min", "precision", "recall", "f1", "auroc", "alpha", "n_events")

    def task_spec(self, cfg: DictConfig, store: RecordingStore) -> WarningTaskSpec:
        """Windows, horizon and steps in samples at the store's sample rate (a config that
        contradicts the store is refused: ``datasets.scleral.rates.task_sample_rate``)."""
        return WarningTaskSpec.for_store(cfg.dataset, store)

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> ScleralWarningDataModule:
        return instantiate(cfg.datamodule)(store, list(fold.train), list(fold.val), list(fold.test), self.task_spec(cfg, store))

    def build_module(self, cfg: DictConfig, dm: ScleralWarningDataModule) -> WarningModule:
        """The fold's module; a baseline with ``model.tune`` gets its level / noise chosen on the
        fold's validation recordings (``tuning.tune_on_validation``)."""
        kwargs = net_kwargs_of(cfg, dm.spec)
        if cfg.model.get("tune"):
            tune_cfg = OmegaConf.to_container(cfg.model.tune, resolve=True)
            kwargs = tune_on_validation(tune_cfg, kwargs, lambda kw: build_module(cfg, dm.spec, kw), dm)
        module = build_module(cfg, dm.spec, kwargs)
        if dm.mean is not None:
            module.set_normalizer(dm.mean, dm.std)
        return module

    def evaluate(self, cfg: DictConfig, dm: ScleralWarningDataModule, preds: list, out_dir: Path,
                 cut: float = 0.5) -> FoldEvaluation:
        """Warning metrics of the test predictions at the probability ``cut`` (the module's tuned one in a fold)."""
        spec = dm.spec
        rec_ids = dm.ids["test"]
        table = collect_predictions(preds, rec_ids)
        table["cut"] = float(cut)   # the decision: prob > cut (the operating-point tables read it back)
        mags = {rid: dm.magnitude(rid) for rid in rec_ids}
        scoring = EventScoring.from_config(cfg.dataset.events, spec.sample_rate_hz)
        metrics, streams = evaluate_predictions(table, mags, spec, scoring, dm.store.manifest, cut=cut)
        out_dir.mkdir(parents=True, exist_ok=True)
        plots = []
        for rid in rec_ids[: int(cfg.evaluation.n_plots)]:
            s = streams[rid]
            t = np.arange(s["lo"], s["hi"]) / spec.sample_rate_hz
            events = unsafe_events(s["magnitude"], spec.threshold_mN, scoring.merge_gap)
            plots.append(
                plot_warning_timeline(
                    t, s["magnitude"], s["warning"], spec.threshold_mN, events, out_dir / f"timeline_{rid}.png",
                    title=f"{cfg.name}: {rid}", prob=s["prob"],
                )
            )
        return FoldEvaluation(metrics, {"predictions": table}, plots)

    def evaluate_fold(self, cfg: DictConfig, dm: ScleralWarningDataModule, outputs: StageOutputs, out_dir: Path) -> FoldEvaluation:
        """``evaluate`` at the module's decision cut (a network's: tuned on the validation windows after
        fitting; a baseline's: 0.5 of its tuned level), plus the values a baseline's tuning chose
        (``tuned.<arg>``, e.g. the level in mN)."""
        last = outputs.last
        module = outputs.models[last]
        evaluation = self.evaluate(cfg, outputs.datamodules.get(last, dm), outputs.predictions[last], out_dir,
                                   cut=float(getattr(module, "decision_cut", 0.5)))
        if cfg.model.get("tune"):
            chosen = dict(outputs.models[outputs.last].hparams.net_kwargs)
            for key in ["level_mN", *(cfg.model.tune.get("grid") or {})]:
                if key in chosen:
                    evaluation.metrics[f"tuned.{key}"] = float(chosen[key])
        return evaluation

    @property
    def reports(self) -> dict[str, Callable[[DictConfig], Any]]:
        return {"tables": tables_from_runs, "replay": replay_study, "checkpoint": evaluate_checkpoint}


FAMILY = ScleralFamily
