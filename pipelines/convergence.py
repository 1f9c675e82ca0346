"""Did a fit converge? A Lightning callback that follows the monitored validation metric and says,
at the end of the fit, at which optimiser step it was best, where the fit ended, and whether it
ended at its budget (``max_steps`` / ``max_epochs``) while the metric was still improving: a fit that
did is a defect of its budget, not a result (the fold loop counts such folds in the parent run and
the tables' footnotes).

"Still improving" means: the fit was not stopped by early stopping and its best validation came
within the last ``window`` validations (``window`` = the early-stopping patience; without early
stopping a fifth of the validations, at least 2), i.e. early stopping would not yet have ended it.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import lightning as L
from lightning.pytorch.callbacks import Callback, EarlyStopping

from core.files import atomic_write_text

RECORD_FILE = "convergence.json"


@dataclass(frozen=True)
class ConvergenceRecord:
    """The record of one fit: optimiser steps (``global_step``), epochs, validations, the monitored
    metric's best and last values, why it ended."""

    monitor: str
    best_step: int
    best_epoch: int
    best_value: float
    last_step: int
    last_epoch: int
    last_value: float
    n_validations: int
    stopped_early: bool
    still_improving: bool

    def metrics(self, prefix: str = "") -> dict[str, float]:
        """Numbers for mlflow / the fold metrics (``convergence.<prefix>best_step`` ...)."""
        p = f"convergence.{prefix}"
        return {f"{p}best_step": float(self.best_step), f"{p}last_step": float(self.last_step),
                f"{p}best_epoch": float(self.best_epoch), f"{p}last_epoch": float(self.last_epoch),
                f"{p}stopped_early": float(self.stopped_early), f"{p}still_improving": float(self.still_improving)}

    def save(self, folder: Path) -> Path:
        path = Path(folder) / RECORD_FILE
        atomic_write_text(path, json.dumps(asdict(self), indent=1))
        return path

    @classmethod
    def load(cls, folder: Path) -> "ConvergenceRecord | None":
        path = Path(folder) / RECORD_FILE
        return cls(**json.loads(path.read_text())) if path.exists() else None


def still_improving(history: list[float], mode: str, window: int, stopped_early: bool) -> bool:
    """Whether the best of ``history`` (the monitored value per validation, in order) lies within
    its last ``window`` entries of a fit that early stopping did not end."""
    finite = [(i, v) for i, v in enumerate(history) if math.isfinite(v)]
    if stopped_early or not finite:
        return False
    best_i = (min if mode == "min" else max)(finite, key=lambda iv: iv[1])[0]   # the first best, as a checkpoint keeps it
    return best_i >= len(history) - max(int(window), 1)


class ConvergenceCallback(Callback):
    """Follows ``monitor`` after every validation (sanity checks excluded); ``record`` after the fit, which
    the global-zero process also saves in ``folder`` when given (``ConvergenceRecord.load``): a fit in spawned
    processes (Lightning's ``ddp_spawn``) leaves the launching process's callback without one."""

    def __init__(self, monitor: str, mode: str = "min", window: int | None = None, folder: Path | None = None) -> None:
        self.monitor, self.mode, self.window, self.folder = monitor, mode, window, folder
        self.history: list[tuple[int, int, float]] = []   # (global step, epoch, value)
        self.record: ConvergenceRecord | None = None

    def state_dict(self) -> dict:
        return {"history": [list(h) for h in self.history]}   # a resumed fit keeps what came before

    def load_state_dict(self, state_dict: dict) -> None:
        self.history = [(int(s), int(e), float(v)) for s, e, v in state_dict.get("history", [])]

    def _observe(self, trainer: L.Trainer) -> None:
        value = trainer.callback_metrics.get(self.monitor)
        if value is None or trainer.sanity_checking:
            return
        entry = (int(trainer.global_step), int(trainer.current_epoch), float(value))
        if self.history and self.history[-1][:2] == entry[:2]:
            self.history[-1] = entry
        else:
            self.history.append(entry)

    def on_validation_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        self._observe(trainer)

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if self.monitor.startswith("train"):   # no validation data: the training loss is the monitor
            self._observe(trainer)

    def on_fit_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        stoppers = [cb for cb in trainer.callbacks if isinstance(cb, EarlyStopping)]
        stopped_early = any(cb.stopped_epoch > 0 for cb in stoppers)
        window = self.window or (int(stoppers[0].patience) if stoppers else max(2, len(self.history) // 5))
        values = [v for _, _, v in self.history]
        if not values:
            return
        finite = [i for i, v in enumerate(values) if math.isfinite(v)]
        best = (min if self.mode == "min" else max)(finite, key=lambda i: values[i]) if finite else 0
        step, epoch, value = self.history[best]
        self.record = ConvergenceRecord(
            monitor=self.monitor, best_step=step, best_epoch=epoch, best_value=value, last_step=int(trainer.global_step),
            last_epoch=self.history[-1][1], last_value=values[-1], n_validations=len(values), stopped_early=stopped_early,
            still_improving=still_improving(values, self.mode, window, stopped_early),
        )
        if self.folder is not None and trainer.is_global_zero:
            self.record.save(self.folder)
