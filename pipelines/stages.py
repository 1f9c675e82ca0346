"""Stages of a fold: the ordered models one fold fits, each a LightningModule or a ``FoldEstimator``,
each with its own checkpoint folder, each resumable on its own (a finished stage is loaded, not
refitted), a later stage built from the earlier ones (a frozen encoder feeding a temporal model, two
networks trained side by side and evaluated together). A single-model family is the one-stage case,
whose checkpoints stay directly in the fold's folder.

With a tracker, each stage of a multi-stage fold has its own mlflow run nested under the fold's run
(``surgforce.kind = stage``): the stage's parameters, its training curves (also in the fold's run
under the stage's prefix), its checkpoint as artifacts; a resumed fold takes over the stage's run
of the interrupted attempt, and a finished stage's run is left as it was."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import lightning as L
import torch
from hydra.utils import instantiate
from omegaconf import DictConfig

from core.errors import ConfigError
from core.files import atomic_write_text
from datasets.seeding import named_seed
from models.checkpoint_io import load_lightning
from pipelines.convergence import ConvergenceRecord
from pipelines.run_context import RunContext
from pipelines.tracking import Tracker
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
    runs: dict[str, str] = field(default_factory=dict)  # stage name -> its nested mlflow run (multi-stage folds)
    convergence: dict[str, ConvergenceRecord] = field(default_factory=dict)  # trained Lightning stages
    decisions: dict[str, dict[str, float]] = field(default_factory=dict)     # what ``tune_decision`` chose per stage

    @property
    def last(self) -> str:
        return list(self.models)[-1]

    def fit_metrics(self) -> dict[str, float]:
        """Per trained stage (``<stage>.`` in a fold of several): its convergence record
        (``convergence.[<stage>.]best_step`` ...) and its tuned decision (``decision.[<stage>.]<name>``);
        ``convergence.n_still_improving``: how many of the fold's stages ended at their budget improving."""
        several = len(self.models) > 1
        out: dict[str, float] = {}
        for stage, rec in self.convergence.items():
            out.update(rec.metrics(f"{stage}." if several else ""))
        if self.convergence:
            out["convergence.n_still_improving"] = float(sum(r.still_improving for r in self.convergence.values()))
        for stage, chosen in self.decisions.items():
            out.update({f"decision.{stage + '.' if several else ''}{k}": float(v) for k, v in chosen.items()})
        return out


def stage_dir(fold_dir: Path, stages: list[Stage], stage: Stage) -> Path:
    """The checkpoint folder of ``stage``: the fold's folder for a single stage, else a subfolder."""
    return fold_dir if len(stages) == 1 else fold_dir / stage.name


def stage_params(stage: Stage, index: int, model: Any, folder: Path) -> dict[str, Any]:
    """What a stage's run records as params: its name, position, class and checkpoint folder, and
    the model's hyperparameters (a LightningModule's ``hparams``, a scikit-learn ``get_params()``
    or a dataclass's scalar / sequence fields; fitted state is left out)."""
    params: dict[str, Any] = {"stage": stage.name, "stage_index": index, "stage_class": f"{type(model).__module__}.{type(model).__qualname__}",
                              "checkpoint_dir": str(folder)}
    simple: tuple[type, ...] = (bool, int, float, str, tuple, list, type(None))
    hp: dict[str, Any] = {}
    if isinstance(model, L.LightningModule):
        hp, simple = dict(model.hparams), (*simple, dict)   # constructor arguments (nested ones flattened by the tracker)
    elif callable(getattr(model, "get_params", None)):
        hp = dict(model.get_params())
    elif dataclasses.is_dataclass(model):
        hp = {f.name: getattr(model, f.name) for f in dataclasses.fields(model)}
    params.update({f"hparams.{k}": _plain(v) for k, v in hp.items() if isinstance(v, simple)})
    return params


def _plain(v: Any) -> Any:
    """Tuples as lists, at any depth (mlflow shows them as JSON)."""
    if isinstance(v, (tuple, list)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    return v


def run_stages(cfg: DictConfig, stages: list[Stage], dm: Any, fold_seed: int, run_id: str, fold_dir: Path, resume: bool,
               tracker: Tracker | None = None, context: RunContext | None = None) -> StageOutputs:
    """Fit (or, resuming, load) and predict every stage in order. The first stage runs on the random
    state the fold was seeded with; each later stage is seeded from (fold seed, stage name), so a
    stage gives the same model whether the stages before it were fitted now or loaded. With
    ``tracker`` and more than one stage, each stage gets a nested run under ``run_id`` (the fold's);
    ``context``: the job's (its fit callbacks go to every fit)."""
    if len({s.name for s in stages}) != len(stages):
        raise ConfigError(f"stage names must be unique, got {[s.name for s in stages]}")
    out = StageOutputs()
    nested = tracker is not None and len(stages) > 1
    for i, stage in enumerate(stages):
        if i > 0:
            L.seed_everything(named_seed(fold_seed, stage.name), workers=True, verbose=False)
        sdm = stage.datamodule(dict(out.models)) if stage.datamodule is not None else dm
        model = stage.build(dict(out.models))
        folder = stage_dir(fold_dir, stages, stage)
        prefix = stage.name if len(stages) > 1 else ""
        stage_run, stage_complete = tracker.stage_run(run_id, stage.name) if nested else (None, False)
        if stage_run is not None and not stage_complete:
            tracker.log_params(stage_run, stage_params(stage, i, model, folder))
        try:
            if isinstance(model, FoldEstimator):
                model, preds, files = _run_estimator(model, sdm, folder, resume)
            else:
                model, preds, files, fit = fit_lightning_stage(cfg, model, sdm, run_id, folder, resume, prefix, stage_run, context)
                if fit.get("convergence") is not None:
                    out.convergence[stage.name] = fit["convergence"]
                if fit.get("decision"):
                    out.decisions[stage.name] = fit["decision"]
        except BaseException:
            if stage_run is not None:
                tracker.fail(stage_run)
            raise
        if stage_run is not None:
            out.runs[stage.name] = stage_run
            if not stage_complete:
                tracker.log_artifacts(stage_run, files, "checkpoint")
                tracker.complete(stage_run)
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


def fit_lightning_stage(cfg: DictConfig, module: L.LightningModule, dm: Any, run_id: str, folder: Path, resume: bool,
                   prefix: str, stage_run: str | None = None, context: RunContext | None = None) -> tuple[Any, list, list[Path], dict[str, Any]]:
    """Fit with checkpoints in ``folder`` (resuming: a finished stage is loaded from its marker's
    checkpoint, an interrupted one continues from ``last.ckpt``), reload the best, tune its decision
    on the validation split (``TaskModule.tune_decision``, stored in the best checkpoint), predict the
    test split on one device. An untrained baseline is saved as ``best.ckpt`` too. The training curves
    go to the fold's run (under ``prefix``) and, when given, to the stage's own run (no prefix).
    Returns the module, its predictions, its files and ``{"convergence": record, "decision": {...}}``."""
    artifacts: list[Path] = []
    fit: dict[str, Any] = {}
    done = folder / STAGE_DONE
    trainable = bool(getattr(module, "trainable", True))  # an untrained baseline says trainable = False
    if trainable:
        if resume and done.exists():
            marker = json.loads(done.read_text())
            best = folder / marker["checkpoint"]   # relative to the stage folder (an absolute path of old markers too)
            log.info("stage already fitted: loading %s", best)
            module = load_lightning(type(module), best)
            fit = {"convergence": ConvergenceRecord.load(folder), "decision": marker.get("decision") or {}}
        else:
            logger: Any = instantiate(cfg.logger, run_id=run_id, prefix=prefix)   # the logger group (conf/logger)
            if stage_run is not None:
                logger = [logger, instantiate(cfg.logger, run_id=stage_run)]
            has_val = _has_val(dm)
            if has_val and not getattr(module, "validation_usable", lambda d: True)(dm):
                log.warning("%s: the validation split cannot select this model (e.g. one class only): it monitors its training "
                            "loss and keeps its default decision", folder)
                has_val = False
            trainer, ckpt, convergence = build_trainer(cfg.trainer, cfg.callbacks, logger, folder, has_val=has_val,
                                                       extra=context.callbacks_for_fit if context is not None else None)
            last = folder / "last.ckpt"
            trainer.fit(module, datamodule=_TrainOnly(dm) if (_has_val(dm) and not has_val) else dm,
                        ckpt_path=str(last) if (resume and last.exists()) else None, weights_only=True)
            best = Path(ckpt.best_model_path) if ckpt.best_model_path else last
            module = load_lightning(type(module), best)
            writer = context is None or context.rank == 0   # under DDP every rank tunes the same cut; one writes it
            decision = _tune_decision(module, dm, best, write=writer) if has_val else {}   # an unusable split tunes nothing
            # a spawned fit's record comes from the folder (saved by its global-zero process)
            record = convergence.record if convergence.record is not None else ConvergenceRecord.load(folder)
            if record is not None:
                if record.still_improving:
                    log.warning("%s ended at its budget (step %d, epoch %d) while %s was still improving (best at step %d): "
                                "raise trainer.max_steps / max_epochs", folder, record.last_step, record.last_epoch, record.monitor, record.best_step)
            fit = {"convergence": record, "decision": decision}
            atomic_write_text(done, json.dumps({"checkpoint": os.path.relpath(best, folder), "decision": decision}))   # the checkout may move
        artifacts.append(best)
    predictor = build_predict_trainer(cfg.trainer)
    preds = predictor.predict(module, dataloaders=dm.predict_dataloader())
    if not trainable:
        # keep a checkpoint of the baseline too, so studies and checkpoint evaluation treat all alike
        folder.mkdir(parents=True, exist_ok=True)
        predictor.save_checkpoint(str(folder / "best.ckpt"))
        artifacts.append(folder / "best.ckpt")
    return module, preds, artifacts, fit


def _tune_decision(module: L.LightningModule, dm: Any, checkpoint: Path, write: bool = True) -> dict[str, float]:
    """The module's decision tuned on ``dm``'s validation split (``tune_decision``), written (``write``: the
    job's writing rank) into the buffers of ``checkpoint`` (atomically), so every later load predicts with it;
    {} without validation data."""
    tune = getattr(module, "tune_decision", None)
    if tune is None or not _has_val(dm):
        return {}
    module.eval()
    with torch.no_grad():
        chosen = {k: float(v) for k, v in (tune(dm) or {}).items()}
    if chosen:
        ck = torch.load(checkpoint, map_location="cpu", weights_only=True)
        for name, buf in module.named_buffers():
            if name in ck["state_dict"]:
                ck["state_dict"][name] = buf.detach().clone()
        if write:
            tmp = checkpoint.with_name(f".{checkpoint.name}.tmp")   # a fixed name: torch.save names the archive after it
            torch.save(ck, tmp)
            os.replace(tmp, checkpoint)
        log.info("decision tuned on the validation recordings: %s", chosen)
    return chosen


class _TrainOnly(L.LightningDataModule):
    """A datamodule's training data without its validation loader (a stage that monitors its training loss)."""

    def __init__(self, dm: Any) -> None:
        super().__init__()
        self.dm = dm

    def train_dataloader(self):
        return self.dm.train_dataloader()

    def __getattr__(self, name: str) -> Any:   # stats and the like the module reads at fit start
        if name == "dm":
            raise AttributeError(name)
        return getattr(self.dm, name)


def _has_val(dm: Any) -> bool:
    """Whether the stage's data has validation recordings (a datamodule lists its splits in ``ids``:
    train / val / test); without them the checkpoint monitor is the training loss."""
    return bool(getattr(dm, "ids", {}).get("val"))
