"""Lightning Trainer of one fold from the ``trainer`` and ``callbacks`` config groups."""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from pathlib import Path

import lightning as L
import torch
from hydra.utils import instantiate
from lightning.pytorch.callbacks import Callback, EarlyStopping, ModelCheckpoint
from omegaconf import DictConfig

from pipelines.convergence import ConvergenceCallback


def progress_bar(trainer_cfg: DictConfig) -> bool:
    """``trainer.enable_progress_bar``; null (the default): only when stderr is a terminal (a bar
    redrawn into a redirected log is noise)."""
    value = trainer_cfg.get("enable_progress_bar")
    return sys.stderr.isatty() if value is None else bool(value)


class RelocatableCheckpoint(ModelCheckpoint):
    """``ModelCheckpoint`` whose saved state names its files relative to its folder (``best.ckpt``, not
    ``/home/me/clone/checkpoints/.../best.ckpt``): a checkpoint is byte-identical whichever checkout
    wrote it (a fresh-clone ``dvc repro`` leaves ``dvc.lock`` unchanged), and a moved checkout still
    resumes with its best score and paths restored (Lightning drops them when the folder differs)."""

    _PATHS = ("best_model_path", "kth_best_model_path", "last_model_path")

    def state_dict(self) -> dict:
        state = super().state_dict()
        root = Path(self.dirpath) if self.dirpath else None
        if root is None:
            return state

        def rel(path: str) -> str:
            return os.path.relpath(path, root) if path else path

        state.update({k: rel(state[k]) for k in self._PATHS if k in state})
        state["best_k_models"] = {rel(k): v for k, v in state.get("best_k_models", {}).items()}
        state["dirpath"] = "."
        return state

    def load_state_dict(self, state_dict: dict) -> None:
        if state_dict.get("dirpath") == "." and self.dirpath:
            root = Path(self.dirpath)

            def absolute(path: str) -> str:
                return str(root / path) if path else path

            state_dict = {**state_dict, "dirpath": self.dirpath,
                          **{k: absolute(state_dict[k]) for k in self._PATHS if k in state_dict},
                          "best_k_models": {absolute(k): v for k, v in state_dict.get("best_k_models", {}).items()}}
        super().load_state_dict(state_dict)


def build_trainer(trainer_cfg: DictConfig, callbacks_cfg: DictConfig, logger, ckpt_dir: Path,
                  has_val: bool, extra: Callable[[str, str], list[Callback]] | None = None) -> tuple[L.Trainer, ModelCheckpoint, ConvergenceCallback]:
    """Trainer with checkpointing (best on the monitored metric, plus ``last.ckpt`` for resuming),
    optional early stopping (which never ends a fit before ``trainer.min_steps`` / ``min_epochs``:
    Lightning keeps training until both are met) and a convergence record; the monitor falls back
    to the training loss without validation. The budget is ``trainer.max_steps`` (optimiser steps)
    and ``trainer.max_epochs``, whichever comes first. Then the callbacks the config chooses
    (``callbacks.extra``: name -> a ``_target_`` node, e.g. Lightning's ``LearningRateMonitor``) and
    last those of ``extra(monitor, mode)`` (the job's ``RunContext.callbacks_for_fit``)."""
    monitor = callbacks_cfg.monitor if has_val else "train_loss"
    ckpt = RelocatableCheckpoint(dirpath=str(ckpt_dir), filename="best", monitor=monitor, mode=callbacks_cfg.mode, save_last=True, save_top_k=1)
    patience = int(callbacks_cfg.early_stopping_patience or 0)
    convergence = ConvergenceCallback(monitor, str(callbacks_cfg.mode), window=patience or None, folder=ckpt_dir)
    callbacks: list[Callback] = [ckpt, convergence]
    if patience > 0:
        callbacks.append(EarlyStopping(monitor=monitor, mode=callbacks_cfg.mode, patience=patience))
    callbacks += [instantiate(node) for _, node in sorted((callbacks_cfg.get("extra") or {}).items())]
    callbacks += extra(monitor, str(callbacks_cfg.mode)) if extra is not None else []
    trainer = instantiate(trainer_cfg, logger=logger, callbacks=callbacks, default_root_dir=str(ckpt_dir),
                          enable_progress_bar=progress_bar(trainer_cfg))
    return trainer, ckpt, convergence


def build_predict_trainer(trainer_cfg: DictConfig) -> L.Trainer:
    """Single-device trainer for prediction: every test window is predicted once, in this process,
    even when training ran distributed (DDP would shard the test set across ranks)."""
    accelerator = trainer_cfg.get("accelerator", "cpu")
    return L.Trainer(
        accelerator="cpu" if accelerator == "auto" else accelerator, devices=1, logger=False,
        enable_progress_bar=progress_bar(trainer_cfg), enable_model_summary=False,
        enable_checkpointing=False,
    )


def set_torch_threads(n: int | None) -> None:
    """Fix torch's intra-op threads (``torch_threads`` in the root configs). One thread by default:
    the reductions then run in one order whatever the machine's core count, so a table regenerated
    on another machine gives the same numbers (features computed with 1 and 2 threads differ by
    ~1e-6, which can move a fold's R² by 0.1), and parallel jobs do not oversubscribe
    the cores. None or 0 keeps torch's default (one thread per core)."""
    if n:
        torch.set_num_threads(int(n))
