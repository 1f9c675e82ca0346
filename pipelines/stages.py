"""Stages of a fold: the ordered models one fold fits, each a LightningModule or a ``FoldEstimator``,
each with its own checkpoint folder, each resumable on its own (a finished stage is loaded, not
refitted), a later stage built from the earlier ones (a frozen encoder feeding a temporal model, two
networks trained side by side and evaluated together). A single-model family is the one-stage case,
whose checkpoints stay directly in the fold's folder."""

from __future__ import annotations

import json
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import lightning as L
from lightning.pytorch.loggers import MLFlowLogger
from omegaconf import DictConfig

from datasets.seeding import named_seed
from datasets.store.writer import atomic_write_text
from pipelines.trainer import build_predict_trainer, build_trainer

log = logging.getLogger(__name__)

STAGE_DONE = "stage.json"  # written atomically when a stage has finished fitting: its checkpoint


@runtime_checkable
class FoldEstimator(Protocol):
    """A model with its own fitting (a scikit-learn estimator): fit on the fold's data, predict its
    test recordings, save and load itself."""

    checkpoint_name: str  # file name of the saved model inside the stage's checkpoint folder

    def fit_fold(self, dm: Any) -> None:
        """Fit on the training split of a set-up datamodule."""

    def predict_fold(self, dm: Any) -> list[dict[str, Any]]:
        """Predictions of the test split, in the family's prediction format."""

    def save(self, path: str | Path) -> Path: ...

    @classmethod
    def load(cls, path: str | Path) -> "FoldEstimator": ...


@dataclass
class Stage:
    """One model of a fold.

    ``build(fitted)`` returns the stage's untrained LightningModule or FoldEstimator, given the
    models of the stages before it (name -> fitted model). ``datamodule(fitted)`` returns the data the
    stage fits and predicts on, set up (default: the fold's datamodule)."""

    name: str
    build: Callable[[dict[str, Any]], Any]
    datamodule: Callable[[dict[str, Any]], Any] | None = None


@dataclass
class StageOutputs:
    """What the stages of one fold produced: fitted models, test predictions and checkpoint files,
    by stage name in stage order."""

    models: dict[str, Any] = field(default_factory=dict)
    predictions: dict[str, list] = field(default_factory=dict)
    datamodules: dict[str, Any] = field(default_factory=dict)
    artifacts: list[Path] = field(default_factory=list)

    @property
    def last(self) -> str:
        return list(self.models)[-1]


def stage_dir(fold_dir: Path, stages: list[Stage], stage: Stage) -> Path:
    """The checkpoint folder of ``stage``: the fold's folder for a single stage, else a subfolder."""
    return fold_dir if len(stages) == 1 else fold_dir / stage.name


def run_stages(cfg: DictConfig, stages: list[Stage], dm: Any, fold_seed: int, run_id: str, fold_dir: Path, resume: bool) -> StageOutputs:
    """Fit (or, resuming, load) and predict every stage in order. The first stage runs on the random
    state the fold was seeded with; each later stage is seeded from (fold seed, stage name), so a
    stage gives the same model whether the stages before it were fitted now or loaded."""
    if len({s.name for s in stages}) != len(stages):
        raise ValueError(f"stage names must be unique, got {[s.name for s in stages]}")
    out = StageOutputs()
    for i, stage in enumerate(stages):
        if i > 0:
            L.seed_everything(named_seed(fold_seed, stage.name), workers=True, verbose=False)
        sdm = stage.datamodule(dict(out.models)) if stage.datamodule is not None else dm
        model = stage.build(dict(out.models))
        folder = stage_dir(fold_dir, stages, stage)
        prefix = stage.name if len(stages) > 1 else ""
        if isinstance(model, FoldEstimator):
            model, preds, files = _run_estimator(model, sdm, folder, resume)
        else:
            model, preds, files = _run_lightning(cfg, model, sdm, run_id, folder, resume, prefix)
        out.models[stage.name], out.predictions[stage.name], out.datamodules[stage.name] = model, preds, sdm
        out.artifacts += files
    return out


def _run_estimator(model: FoldEstimator, dm: Any, folder: Path, resume: bool) -> tuple[Any, list, list[Path]]:
    """Fit (or, resuming, load the stage's saved model), save atomically, predict."""
    path = folder / model.checkpoint_name
    if resume and path.exists():
        log.info("loading the fitted model of this stage from %s", path)
        model = type(model).load(path)
    else:
        model.fit_fold(dm)
        model.save(path)
    return model, model.predict_fold(dm), [path]


def _run_lightning(cfg: DictConfig, module: L.LightningModule, dm: Any, run_id: str, folder: Path, resume: bool,
                   prefix: str) -> tuple[Any, list, list[Path]]:
    """Fit with checkpoints in ``folder`` (resuming: a finished stage is loaded from its marker's
    checkpoint, an interrupted one continues from ``last.ckpt``), reload the best, predict the test
    split on one device. An untrained baseline is saved as ``best.ckpt`` too."""
    artifacts: list[Path] = []
    done = folder / STAGE_DONE
    trainable = bool(getattr(module, "trainable", True))  # an untrained baseline says trainable = False
    if trainable:
        if resume and done.exists():
            best = Path(json.loads(done.read_text())["checkpoint"])
            log.info("stage already fitted: loading %s", best)
        else:
            logger = MLFlowLogger(experiment_name=cfg.tracking.experiment, tracking_uri=cfg.tracking.uri, run_id=run_id, prefix=prefix)
            trainer, ckpt = build_trainer(cfg.trainer, cfg.callbacks, logger, folder, has_val=_has_val(dm))
            last = folder / "last.ckpt"
            trainer.fit(module, datamodule=dm, ckpt_path=str(last) if (resume and last.exists()) else None)
            best = Path(ckpt.best_model_path) if ckpt.best_model_path else last
            atomic_write_text(done, json.dumps({"checkpoint": str(best)}))
        module = type(module).load_from_checkpoint(str(best), map_location="cpu")
        artifacts.append(best)
    predictor = build_predict_trainer(cfg.trainer)
    preds = predictor.predict(module, dataloaders=dm.predict_dataloader())
    if not trainable:
        # keep a checkpoint of the baseline too, so studies and checkpoint evaluation treat all alike
        folder.mkdir(parents=True, exist_ok=True)
        predictor.save_checkpoint(str(folder / "best.ckpt"))
        artifacts.append(folder / "best.ckpt")
    return module, preds, artifacts


def _has_val(dm: Any) -> bool:
    """Whether the stage's data has validation recordings (a datamodule lists its splits in ``ids``:
    train / val / test); without them the checkpoint monitor is the training loss."""
    return bool(getattr(dm, "ids", {}).get("val"))
