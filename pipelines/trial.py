"""The job side of an Optuna study: a train.py job launched by the Optuna sweeper
(``hydra_plugins/surgforce_optuna_sweeper``) is one trial of the study. The sweeper names the trial
with the overrides ``+optuna.storage``, ``+optuna.study``, ``+optuna.trial`` (its number) and
``+optuna.study_run`` (the mlflow run of the study); this module

- loads that trial from the study's storage (the job may run in another process or on another host),
- reports the monitored validation metric (``callbacks.monitor``, e.g. ``val_loss``) after every
  validation epoch of every fit and stops a hopeless trial with ``optuna.TrialPruned`` when the
  study's pruner says so (the pruner is the sweeper's ``optuna_config.pruner``),
- gives the experiment's parent run the tags that nest it under the study run.

Steps: the k-th fit of the job (folds in protocol order, the stages of a fold in order) reports its
epoch e at step ``k * trainer.max_epochs + e``, so a pruner compares the same fold and stage at the
same epoch across trials. The reported value is the monitored metric with the sign that makes it
agree with the study's direction (a study that maximises a validation F1 gets ``-val_loss``): a
pruner reads "worse" from the study's direction.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import optuna
from lightning.pytorch.callbacks import Callback
from omegaconf import DictConfig

from core.errors import ConfigError
from pipelines.tracking import PARENT_TAG, STOPPED_TAG, STUDY_TAG

log = logging.getLogger(__name__)

TRIAL_TAG = "surgforce.trial"   # on a trial's parent run: the trial's number in the study
PRUNED_TAG = STOPPED_TAG         # on the runs of a pruned trial: why (step, value); the runs are KILLED


@dataclass(frozen=True)
class TrialRef:
    """Where a job finds its trial: the optuna storage URL, the study's name, the trial's number and the
    mlflow run id of the study (None when the sweeper logs no study run)."""

    storage: str
    study: str
    number: int
    study_run: str | None = None

    def overrides(self) -> tuple[str, ...]:
        """The Hydra overrides that name this trial in a job (quoted: a URL or a run id is a string)."""
        out = (f"+optuna.storage='{self.storage}'", f"+optuna.study='{self.study}'", f"+optuna.trial={self.number}")
        return out + ((f"+optuna.study_run='{self.study_run}'",) if self.study_run else ())


def trial_ref(cfg: DictConfig) -> TrialRef | None:
    """The trial this job is (from ``cfg.optuna``), or None outside an Optuna study."""
    node = cfg.get("optuna") if hasattr(cfg, "get") else None
    if not node or node.get("trial") is None:
        return None
    missing = [k for k in ("storage", "study") if not node.get(k)]
    if missing:
        raise ConfigError(f"config optuna: a trial needs optuna.{' and optuna.'.join(missing)} (set by the Optuna sweeper)")
    return TrialRef(str(node.storage), str(node.study), int(node.trial), str(node.study_run) if node.get("study_run") else None)


def trial_run_tags(cfg: DictConfig) -> dict[str, str]:
    """Tags of the experiment's parent run in a trial: nested under the study run, with the study and
    trial number; none outside a study."""
    ref = trial_ref(cfg)
    if ref is None:
        return {}
    tags = {STUDY_TAG: ref.study, TRIAL_TAG: str(ref.number)}
    if ref.study_run:
        tags[PARENT_TAG] = ref.study_run
    return tags


def pruned_reason(exc: BaseException) -> str | None:
    """Why a trial was pruned, when ``exc`` is Optuna's pruning signal; else None."""
    return (str(exc) or "pruned by the study's pruner") if isinstance(exc, optuna.TrialPruned) else None


def load_trial(ref: TrialRef, pruner: optuna.pruners.BasePruner | None = None) -> optuna.Trial:
    """The running trial ``ref`` from its storage, on a study object that prunes with ``pruner``
    (the pruner is not kept in the storage: each process gives its own; None: never prune)."""
    storage = optuna.storages.get_storage(ref.storage)
    study_id = storage.get_study_id_from_name(ref.study)
    trial_id = storage.get_trial_id_from_study_id_trial_number(study_id, ref.number)
    study = optuna.load_study(study_name=ref.study, storage=storage, pruner=pruner if pruner is not None else optuna.pruners.NopPruner())
    return optuna.Trial(study, trial_id)


class EpochReporter:
    """Reports the monitored metric of every validation epoch to ``trial`` and prunes; one instance per
    job, whose ``callback`` is one of the job's ``RunContext.fit_callbacks`` (one callback per fit).
    ``stride``: steps reserved per fit (``trainer.max_epochs``)."""

    def __init__(self, trial: optuna.Trial, stride: int) -> None:
        self.trial = trial
        self.stride = max(1, int(stride))
        self.fits = 0
        self.maximize = trial.study.direction == optuna.study.StudyDirection.MAXIMIZE

    def callback(self, monitor: str, monitor_mode: str) -> Callback | None:
        """A pruning callback for the next fit, or None when the fit has no validation metric to report.
        ``monitor_mode``: 'min' or 'max', the monitor's better direction (``callbacks.mode``)."""
        if not monitor.startswith("val"):
            return None
        sign = -1.0 if (monitor_mode == "min") == self.maximize else 1.0
        cb = _PruningCallback(self, monitor, sign, self.fits * self.stride)
        self.fits += 1
        return cb


class _PruningCallback(Callback):
    """After each validation epoch (not the sanity check): report ``sign * monitor`` at ``offset + epoch``,
    raise ``optuna.TrialPruned`` when the pruner says so (the decision of rank 0, on every rank)."""

    def __init__(self, reporter: EpochReporter, monitor: str, sign: float, offset: int) -> None:
        self.reporter, self.monitor, self.sign, self.offset = reporter, monitor, sign, offset

    def on_validation_end(self, trainer: Any, pl_module: Any) -> None:
        if trainer.sanity_checking:
            return
        value = trainer.callback_metrics.get(self.monitor)
        if value is None:
            return
        step = self.offset + int(trainer.current_epoch)
        prune = False
        if trainer.is_global_zero:
            reported = self.sign * float(value)
            self.reporter.trial.report(reported, step)
            prune = bool(self.reporter.trial.should_prune())
        prune = bool(trainer.strategy.broadcast(prune, src=0))
        if prune:
            msg = f"trial {self.reporter.trial.number} pruned at step {step} ({self.monitor} = {float(value):.6g})"
            log.info(msg)
            raise optuna.TrialPruned(msg)


def job_pruner() -> optuna.pruners.BasePruner | None:
    """The sweeper's pruner (``hydra.sweeper.optuna_config.pruner``) from this job's Hydra config; None
    (no pruning) when it is null or the job has no Hydra config."""
    from hydra.core.hydra_config import HydraConfig
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    if not HydraConfig.initialized():
        return None
    node = OmegaConf.select(HydraConfig.get(), "sweeper.optuna_config.pruner", default=None)
    return instantiate(node) if node else None


@contextmanager
def trial_pruning(cfg: DictConfig, pruner: optuna.pruners.BasePruner | None = None) -> Iterator[EpochReporter | None]:
    """This job's trial reporter (None outside a study): its ``callback`` goes into the job's
    ``RunContext.fit_callbacks``, so every fit reports to the trial and may prune it.
    ``pruner``: by default the sweeper's (``job_pruner``)."""
    ref = trial_ref(cfg)
    if ref is None:
        yield None
        return
    trial = load_trial(ref, pruner if pruner is not None else job_pruner())
    yield EpochReporter(trial, int(cfg.trainer.get("max_epochs") or 1))
