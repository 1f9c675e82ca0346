"""The suture family's entry: store (simulate / open), the fold's frames, the stages of a fold
(stage 1 the light Inception-ResNet-v2 encoder, which is also comparison network 2; stage 2 the
proposed temporal network on its frozen features and the tool position; comparison networks 1 and
3; the trivial baselines: training mean, ridge and a small LSTM on the tool position alone), RMSE /
Max-AE per view and per skin x condition, traces and the error against view angle, Tables 1 and 2,
the blind-test-set report."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError, UnknownNameError
from datasets.store.reader import RecordingStore
from datasets.suture.datamodule import FeatureWindows, SutureDataModule
from models.suture.module import WindowForceModule
from pipelines.families.base import Family, FoldEvaluation
from pipelines.families.suture.blind import suture_blind_report
from pipelines.families.suture.metrics import METHODS, method_metrics
from pipelines.families.suture.plots import plot_error_vs_view, plot_traces
from pipelines.families.suture.tables import error_vs_view_points, suture_tables_from_runs, write_experiment_tables
from pipelines.protocols import Fold
from pipelines.stages import Stage, StageOutputs


def _np(v: Any) -> np.ndarray:
    return v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else np.asarray(v)


def _cat(preds: list[dict], key: str) -> np.ndarray:
    return np.concatenate([_np(p[key]).reshape(-1) for p in preds])


def _container(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


class SutureFamily(Family):
    """What the fold loop and evaluate.py need of the suture family."""

    name = "suture"
    benchmarks = "benchmarks.suture"
    main_metrics = ("rmse_proposed", "maxae_proposed", "rmse_comparison1", "rmse_comparison2", "rmse_comparison3", "rmse_mean",
                    "rmse_ridge_position", "rmse_lstm_position", "rmse_proposed_imagenet", "rmse_comparison2_imagenet")

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> SutureDataModule:
        if cfg.dataset.get("torch_threads"):
            torch.set_num_threads(int(cfg.dataset.torch_threads))
        stored_hw = None if cfg.model.get("input_hw") else store.shape(fold.train[0] if fold.train else fold.test[0], "frames")[1:3]
        build = instantiate(cfg.datamodule)
        ids = (list(fold.train), list(fold.val), list(fold.test))
        return build(store, *ids) if stored_hw is None else build(store, *ids, input_hw=tuple(int(v) for v in stored_hw))

    def stages(self, cfg: DictConfig, dm: SutureDataModule) -> list[Stage]:
        m = cfg.model
        shared_features: dict[str, np.ndarray] = {}
        windows: dict[tuple, FeatureWindows] = {}

        def feature_data(fitted: dict, window: int, use_position: bool, spec: DictConfig, enc: str = "encoder") -> FeatureWindows:
            key = (id(fitted[enc]), window, use_position)
            if key not in windows:
                if shared_features.get("_encoder") is not fitted[enc]:
                    shared_features.clear()
                    shared_features["_encoder"] = fitted[enc]
                windows[key] = FeatureWindows(dm, fitted[enc], window, use_position, int(cfg.dataset.loader.window_batch_size),
                                              int(spec.windows_per_epoch), shared_features, int(spec.get("chunk", 16)))
            return windows[key]

        def head(spec: DictConfig, enc: str = "encoder") -> Callable[[dict], WindowForceModule]:
            """The stage's temporal head (``spec.module``) on the features of the fitted ``enc``."""
            return lambda fitted: instantiate(spec.module, feature_dim=int(fitted[enc].feature_dim))

        def build(spec: DictConfig) -> Callable[[dict], Any]:
            """A stage that needs nothing of the fold's fitted stages: ``spec.module`` as it is."""
            return lambda fitted: instantiate(spec.module)

        def position_windows() -> FeatureWindows:
            s = m.lstm_position   # no encoder: windows of the position inputs alone, its own (empty) feature cache
            return FeatureWindows(dm, None, int(s.window), True, int(cfg.dataset.loader.window_batch_size), int(s.windows_per_epoch),
                                  None, int(s.get("chunk", 16)), position_only=True)

        builders = {
            "encoder": Stage("encoder", build(m.encoder)),
            "proposed": Stage("proposed", head(m.proposed),
                              datamodule=lambda f: feature_data(f, int(m.proposed.window), True, m.proposed)),
            "comparison1": Stage("comparison1", head(m.comparison1),
                                 datamodule=lambda f: feature_data(f, 1, True, m.comparison1)),
            "comparison3": Stage("comparison3", build(m.comparison3)),
            "mean": Stage("mean", build(m.mean)),
            "ridge_position": Stage("ridge_position", build(m.ridge)),
            "lstm_position": Stage("lstm_position", build(m.lstm_position), datamodule=lambda f: position_windows()),
            "encoder_imagenet": Stage("encoder_imagenet", build(m.encoder_imagenet)),
            "proposed_imagenet": Stage("proposed_imagenet", head(m.proposed, "encoder_imagenet"),
                                       datamodule=lambda f: feature_data(f, int(m.proposed.window), True, m.proposed, "encoder_imagenet")),
        }
        names = list(m.stages)
        unknown = [n for n in names if n not in builders]
        if unknown:
            raise UnknownNameError(f"unknown suture stage(s) {unknown}; valid: {', '.join(builders)}")
        if any(n in ("proposed", "comparison1") for n in names) and "encoder" not in names:
            raise ConfigError("the proposed network and comparison network 1 need stage 'encoder' (their frozen features)")
        if "proposed_imagenet" in names and "encoder_imagenet" not in names:
            raise ConfigError("stage proposed_imagenet needs stage 'encoder_imagenet' (its frozen features)")
        return [builders[n] for n in names]

    def prediction_table(self, dm: SutureDataModule, outputs: StageOutputs) -> tuple[pd.DataFrame, list[str]]:
        """One row per test frame: recording_id, step, t_s, view_deg, skin, condition, force_true and
        ``pred_<method>`` of every method whose stage ran."""
        man = dm.store.manifest.set_index("recording_id")
        methods = [meth for meth, stage in METHODS.items() if stage in outputs.predictions]
        first = outputs.predictions[METHODS[methods[0]]]
        rec, step = _cat(first, "rec").astype(int), _cat(first, "step").astype(int)
        ids = np.asarray(dm.all_ids)[rec]
        table = pd.DataFrame({"recording_id": ids, "step": step, "force_true": _cat(first, "y")})
        table["t_s"] = [float(dm.sequences[r].time[s] - dm.sequences[r].time[0]) for r, s in zip(ids, step, strict=True)]
        for col in ("view_deg", "skin", "condition", "target_n"):
            table[col] = man.loc[ids, col].to_numpy()
        for meth in methods:
            p = outputs.predictions[METHODS[meth]]
            if not (np.array_equal(_cat(p, "rec"), rec) and np.array_equal(_cat(p, "step"), step)):
                raise RuntimeError(f"stage {METHODS[meth]} predicted the test frames in another order")
            table[f"pred_{meth}"] = _cat(p, "pred")
        return table, methods

    def evaluate_fold(self, cfg: DictConfig, dm: SutureDataModule, outputs: StageOutputs, out_dir: Path) -> FoldEvaluation:
        table, methods = self.prediction_table(dm, outputs)
        man = dm.store.manifest.set_index("recording_id")
        train_views = sorted({int(v) for v in man.loc[dm.ids["train"], "view_deg"]}) if dm.ids["train"] else []
        metrics = method_metrics(table, methods, train_views)
        out_dir.mkdir(parents=True, exist_ok=True)
        plots = []
        n_plots = int(cfg.evaluation.n_plots)
        if n_plots > 0:
            shown = []
            cells = sorted({(str(s), int(c)) for s, c in zip(table["skin"], table["condition"], strict=True)})
            for k, view in enumerate(cfg.dataset.plots.trace_views):
                # Fig. 6: view k shows skin x condition cell k (in turn), whatever the number of targets per cell
                at_view = table[table["view_deg"] == int(view)]
                skin, cond = cells[k % len(cells)] if cells else ("", 0)
                cands = at_view[(at_view["skin"].astype(str) == skin) & (at_view["condition"] == cond)]["recording_id"].unique()
                cands = cands if len(cands) else at_view["recording_id"].unique()
                if len(cands):
                    shown.append(cands[0])
            shown = shown or list(table["recording_id"].unique()[:n_plots])  # one sequence per trace view (Fig. 6), else the first ones
            plots.append(plot_traces(table, shown, methods, out_dir / "traces.png", title=f"{cfg.name}: ground truth vs estimate"))
            plots.append(plot_error_vs_view(error_vs_view_points([metrics], methods), out_dir / "error_vs_view.png",
                                            title=f"{cfg.name}: RMSE against the distance from the training views"))
        return FoldEvaluation(metrics, {"predictions": table}, plots)

    def stage_metrics(self, stage: str, metrics: dict[str, float]) -> dict[str, float]:
        """The fold metrics of the methods whose predictions ``stage`` makes (``METHODS``): their
        RMSE / Max-AE pooled, per view and per cell, on test and (``val/``) validation sequences."""
        own = {f"{kind}_{meth}" for meth, st in METHODS.items() if st == stage for kind in ("rmse", "maxae")}
        return {k: v for k, v in metrics.items() if k.removeprefix("val/").split(".", 1)[0] in own}

    def experiment_tables(self, cfg: DictConfig, folds: list[tuple[str, dict[str, float]]], out_dir: Path) -> list[Path]:
        return write_experiment_tables(str(cfg.name), folds, out_dir, list(cfg.dataset.get("table_views", [90, 65, 55, 30])))

    @property
    def reports(self) -> dict[str, Callable[[DictConfig], Any]]:
        return {"tables": suture_tables_from_runs, "blind": suture_blind_report}


FAMILY = SutureFamily
