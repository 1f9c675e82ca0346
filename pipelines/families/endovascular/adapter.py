"""The endovascular family's entry: store (simulate / open), the fold's images and force windows
(leave-one-phantom-out; the training data chosen by case: "case data" or "multi-data"), the stages
of a fold (``action``: the action probability estimator; ``force``: the force-mode recogniser;
``force_threshold``: the threshold baseline of the force mode), the per-fold evaluation (action
accuracy per action and balanced, beside the majority-action baseline; force-mode accuracy per class
and balanced, beside the threshold), and the closed-loop navigation study (``evaluate.py
mode=navigation``: Table 1, the case III figure, recoveries, Fig. 9 / 10 style plots)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig

from core.errors import UnknownNameError
from datasets.endovascular.datamodule import EndovascularDataModule, ForceData, case_group
from datasets.store.reader import RecordingStore
from models.endovascular.baselines import ThresholdForceMode
from models.endovascular.module import ActionModule, ForceModeModule
from pipelines.families.base import Family, FoldEvaluation
from pipelines.metrics.classification import per_class_metrics
from pipelines.plots import plot_confusion
from pipelines.protocols import Fold
from pipelines.stages import Stage, StageOutputs

STAGES = ("action", "force", "force_threshold")
STAGE_PREFIX = {"action": ("action.", "majority."), "force": ("force.",), "force_threshold": ("threshold.",)}
FORCE_MODES = ("normal", "abnormal")


def _np(v: Any) -> np.ndarray:
    return v.detach().cpu().numpy() if isinstance(v, torch.Tensor) else np.asarray(v)


def _cat(preds: list[dict], key: str) -> np.ndarray:
    """One per-sample field of a stage's prediction batches, concatenated (n,)."""
    return np.concatenate([_np(p[key]).reshape(-1) for p in preds]) if preds else np.zeros(0)


class ThresholdFoldEstimator:
    """``ThresholdForceMode`` as a ``FoldEstimator``: fitted on the training force windows (never the
    test ones), predicts every test window."""

    checkpoint_name = "best.json"

    def __init__(self, rule: ThresholdForceMode | None = None) -> None:
        self.rule = rule or ThresholdForceMode()

    def fit_fold(self, dm: ForceData) -> None:
        self.rule.fit(*dm.arrays("train"))

    def predict_fold(self, dm: ForceData) -> list[dict[str, Any]]:
        x, y = dm.arrays("test")
        d = dm.split("test")
        b = d.__getitems__(np.arange(len(d))) if len(d) else {"rec": np.zeros(0, int), "step": np.zeros(0, int)}
        return [{"pred": self.rule.predict(x), "y": y, "rec": _np(b["rec"]), "step": _np(b["step"])}]

    def save(self, path: str | Path) -> Path:
        return self.rule.save(path)

    @classmethod
    def load(cls, path: str | Path) -> "ThresholdFoldEstimator":
        return cls(ThresholdForceMode.load(path))


class EndovascularFamily(Family):
    """What the fold loop and evaluate.py need of the endovascular family."""

    name = "endovascular"
    benchmarks = "benchmarks.endovascular"
    main_metrics = ("action.accuracy", "action.balanced_accuracy", "majority.accuracy", "force.acc_level0", "force.acc_level1",
                    "force.balanced_accuracy", "threshold.acc_level0", "threshold.acc_level1", "threshold.balanced_accuracy")

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> EndovascularDataModule:
        if cfg.dataset.get("torch_threads"):
            torch.set_num_threads(int(cfg.dataset.torch_threads))
        return instantiate(cfg.datamodule)(store, list(fold.train), list(fold.val), list(fold.test))

    def stages(self, cfg: DictConfig, dm: EndovascularDataModule) -> list[Stage]:
        m = cfg.model

        def action(fitted: dict) -> ActionModule:
            kind = str(m.action.class_weight)
            return instantiate(m.action.module, class_weight=dm.action_class_weight(kind) if kind != "none" else None)

        def force(fitted: dict) -> ForceModeModule:
            weight = dm.force_class_weight() if str(m.force.class_weight) == "balanced" else None
            module = instantiate(m.force.module, class_weight=weight)
            module.set_force_stats(*dm.force_stats())
            return module

        builders = {
            "action": Stage("action", action, datamodule=lambda f: dm.action),
            "force": Stage("force", force, datamodule=lambda f: dm.force),
            "force_threshold": Stage("force_threshold", lambda f: ThresholdFoldEstimator(), datamodule=lambda f: dm.force),
        }
        names = list(m.stages)
        unknown = [n for n in names if n not in builders]
        if unknown or not names:
            raise UnknownNameError(f"unknown endovascular stage(s) {unknown or '(none given)'} in model.stages; valid: {', '.join(builders)}")
        return [builders[n] for n in names]

    # -- evaluation -------------------------------------------------------------------------------
    def _frame(self, dm: EndovascularDataModule, preds: list[dict]) -> pd.DataFrame:
        ids = np.asarray(dm.all_ids)
        rec = _cat(preds, "rec").astype(int)
        man = dm.store.manifest.set_index("recording_id")
        table = pd.DataFrame({"recording_id": ids[rec], "step": _cat(preds, "step").astype(int), "y": _cat(preds, "y").astype(int),
                              "pred": _cat(preds, "pred").astype(int)})
        for col in ("case", "phantom", "phantom_kind"):
            if col in man.columns:
                table[col] = man.loc[table["recording_id"], col].astype(str).to_numpy()
        return table

    def evaluate_fold(self, cfg: DictConfig, dm: EndovascularDataModule, outputs: StageOutputs, out_dir: Path) -> FoldEvaluation:
        """Metrics of the test recordings (the held-out phantoms): ``action.*`` (``acc_level<a>`` the
        recall of action a, accuracy, balanced accuracy, per case group ``action.accuracy.<group>``),
        ``majority.accuracy`` (the most frequent training action), ``force.*`` and ``threshold.*``
        (``acc_level0`` normal, ``acc_level1`` abnormal, balanced accuracy); predictions and confusion plots."""
        out_dir.mkdir(parents=True, exist_ok=True)
        metrics: dict[str, float] = {}
        tables: dict[str, pd.DataFrame] = {}
        figures: list[Path] = []
        plots = int(cfg.evaluation.n_plots) > 0
        n_actions = int(cfg.model.action.n_actions)
        if "action" in outputs.predictions:
            t = self._frame(dm, outputs.predictions["action"])
            metrics.update(per_class_metrics(t["y"].to_numpy(), t["pred"].to_numpy(), n_actions, prefix="action."))
            if "case" in t.columns:
                for group, rows in t.groupby(t["case"].map(case_group)):
                    metrics[f"action.accuracy.{group}"] = float((rows["y"] == rows["pred"]).mean())
            majority = dm.action_majority()
            metrics["majority.accuracy"] = float((t["y"] == majority).mean()) if len(t) else float("nan")
            metrics["majority.action"] = float(majority)
            metrics["action.n_train_images"] = float(len(dm.images["train"].labels))   # originals of the training recordings
            metrics["action.n_train_pool"] = float(len(dm.images["train"]))            # after the augmentation (x copies)
            tables["action_predictions"] = t
            if plots and len(t):
                cm = np.array([[metrics[f"action.cm_{i}_{j}"] for j in range(n_actions)] for i in range(n_actions)])
                names = [a.name for a in _actions()][:n_actions] if _actions() else [str(i) for i in range(n_actions)]
                figures.append(plot_confusion(cm, names, out_dir / "action_confusion.png", title=f"{cfg.name}: {out_dir.name} actions"))
        for stage, prefix in (("force", "force."), ("force_threshold", "threshold.")):
            if stage not in outputs.predictions:
                continue
            t = self._frame(dm, outputs.predictions[stage])
            metrics.update(per_class_metrics(t["y"].to_numpy(), t["pred"].to_numpy(), 2, prefix=prefix))
            if stage == "force_threshold":
                metrics["threshold.threshold_n"] = float(outputs.models[stage].rule.threshold_n)
            tables[f"{stage}_predictions"] = t
            if plots and len(t):
                cm = np.array([[metrics[f"{prefix}cm_{i}_{j}"] for j in range(2)] for i in range(2)])
                figures.append(plot_confusion(cm, list(FORCE_MODES), out_dir / f"{stage}_confusion.png", title=f"{cfg.name}: {out_dir.name} {stage}"))
        return FoldEvaluation(metrics, tables, figures)

    def stage_metrics(self, stage: str, metrics: dict[str, float]) -> dict[str, float]:
        """The fold metrics of one stage (by prefix) for the stage's nested run."""
        return {k: v for k, v in metrics.items() if k.startswith(STAGE_PREFIX.get(stage, ("\0",)))}

    def experiment_tables(self, cfg: DictConfig, folds: list[tuple[str, dict[str, float]]], out_dir: Path) -> list[Path]:
        from pipelines.families.endovascular.tables import write_offline_table

        return write_offline_table(folds, out_dir, str(cfg.name))

    @property
    def reports(self) -> dict[str, Callable[[DictConfig], Any]]:
        from pipelines.families.endovascular.dagger import dagger_stage
        from pipelines.families.endovascular.navigation import navigation_study
        from pipelines.families.endovascular.tables import endovascular_tables_from_runs

        return {"dagger": dagger_stage, "navigation": navigation_study, "tables": endovascular_tables_from_runs}


def _actions() -> tuple:
    """The simulator's actions (label order) when its module is present."""
    try:
        from datasets.endovascular.actions import ACTIONS
    except ImportError:
        return ()
    return tuple(ACTIONS)


FAMILY = EndovascularFamily
