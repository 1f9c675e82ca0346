"""The Lightning task base the model families share: the training and validation steps written
once, named input normalisers kept as buffers, Adam over parameter groups, per-group clipping, and
the parts of the training recipe that live in the model:

- target standardisation (regression): ``add_target_normalizer`` registers ``target_mean`` /
  ``target_std`` buffers, filled at fit start from the datamodule's ``target_stats()`` (training
  recordings only); the network predicts standardised targets, ``from_target_z`` brings them back to
  the target's units inside ``forward`` (so predictions and exported predictors are in N), and
  ``target_z`` standardises the residual inside the loss;
- a decision tuned on validation after fitting (classification): ``tune_decision(dm)`` sets the
  module's decision buffers (a cut, class offsets) from the validation recordings, by the code of
  ``models.decision_cut`` that also tunes the baselines; the stage runner stores them in the checkpoint.

A family's module subclasses ``TaskModule``, saves its hyperparameters (``lr`` and
``weight_decay`` among them), builds its network and implements ``batch_loss``; the other hooks
(``update_val_metrics``, ``batch_size``, ``param_groups``, ``tune_decision``) have defaults.
"""

from __future__ import annotations

from typing import Any

import lightning as L
import numpy as np
import torch
from torchmetrics import Metric

from core.errors import ConfigError


class TaskModule(L.LightningModule):
    """Logs ``train_loss`` (epoch mean) and ``val_loss``, both on the progress bar and averaged
    across processes, plus the metrics of ``update_val_metrics``; a checkpoint monitors ``val_loss``."""

    trainable = True

    # -- normalisers: buffers, so that checkpoints carry the training fold's statistics ----------

    def add_normalizer(self, name: str, size: int) -> None:
        """Buffers ``<name>_mean`` = 0 and ``<name>_std`` = 1, both (size,), in the input's units."""
        self.register_buffer(f"{name}_mean", torch.zeros(size))
        self.register_buffer(f"{name}_std", torch.ones(size))

    def set_normalizer_stats(self, name: str, mean: np.ndarray, std: np.ndarray) -> None:
        """Copy ``mean`` and ``std`` (any shape of ``size`` elements) into the ``name`` buffers as float32."""
        getattr(self, f"{name}_mean").copy_(torch.as_tensor(mean, dtype=torch.float32).reshape(-1))
        getattr(self, f"{name}_std").copy_(torch.as_tensor(std, dtype=torch.float32).reshape(-1))

    def normalize(self, name: str, x: torch.Tensor) -> torch.Tensor:
        """(..., size) input standardised by the ``name`` buffers."""
        return (x - getattr(self, f"{name}_mean")) / getattr(self, f"{name}_std")

    # -- target standardisation (regression) -----------------------------------------------------

    def add_target_normalizer(self, size: int) -> None:
        """Buffers ``target_mean`` = 0 and ``target_std`` = 1, both (size,), in the target's units (N)."""
        self.add_normalizer("target", size)

    @property
    def standardizes_target(self) -> bool:
        return hasattr(self, "target_mean")

    def target_z(self, y: torch.Tensor) -> torch.Tensor:
        """(..., size) target or residual in its units -> standardised; identity without a target normaliser."""
        return y / self.target_std if self.standardizes_target else y

    def from_target_z(self, z: torch.Tensor) -> torch.Tensor:
        """(..., size) standardised network output -> the target's units; identity without a target normaliser."""
        return z * self.target_std + self.target_mean if self.standardizes_target else z

    def on_fit_start(self) -> None:
        """Target statistics of the training recordings (``datamodule.target_stats()`` -> (mean, std))."""
        dm = getattr(self.trainer, "datamodule", None)
        if self.standardizes_target and dm is not None and hasattr(dm, "target_stats"):
            mean, std = dm.target_stats()
            self.set_normalizer_stats("target", np.asarray(mean, float), np.maximum(np.asarray(std, float), 1e-6))

    # -- hooks ------------------------------------------------------------------------------------

    def batch_loss(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        """(scalar loss, model output) of one batch; the output goes to ``update_val_metrics``."""
        raise NotImplementedError(f"{type(self).__name__} must implement batch_loss(batch) -> (loss, output)")

    def update_val_metrics(self, batch: dict, output: torch.Tensor) -> dict[str, Metric]:
        """Update the validation metrics on one batch; returns them by logged name (default: none)."""
        return {}

    def batch_size(self, batch: dict) -> int:
        """Samples in ``batch`` (weights the epoch means): the length of its targets ``y``."""
        return len(batch["y"])

    def validation_usable(self, dm: Any) -> bool:
        """Whether ``dm``'s validation split can select this module's checkpoint and stop its training
        (e.g. a classifier needs both classes there); when not, the stage monitors its training loss,
        as a stage without validation data does. Default: yes."""
        return True

    def tune_decision(self, dm: Any) -> dict[str, float]:
        """Choose the module's decision (cut, class offsets) on ``dm``'s validation split after fitting,
        store it in buffers and return it by name (logged as ``decision.<name>``); default: nothing to tune."""
        return {}

    def param_groups(self) -> list[dict[str, Any]]:
        """Optimiser parameter groups (settings not given come from hparams); default: one group of all parameters."""
        return [{"params": list(self.parameters())}]

    # -- the loop ---------------------------------------------------------------------------------

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        loss, _ = self.batch_loss(batch)
        self.log("train_loss", loss, on_step=False, on_epoch=True, prog_bar=True, batch_size=self.batch_size(batch), sync_dist=True)
        return loss

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        loss, output = self.batch_loss(batch)
        n = self.batch_size(batch)
        self.log("val_loss", loss, on_epoch=True, prog_bar=True, batch_size=n, sync_dist=True)
        for name, metric in self.update_val_metrics(batch, output).items():
            self.log(name, metric, on_epoch=True, batch_size=n)

    def configure_optimizers(self) -> torch.optim.Optimizer:
        groups = self.param_groups()
        if not any(len(g["params"]) for g in groups):
            raise ConfigError(f"{type(self).__name__} has no parameters to optimise (a baseline is not trained)")
        return torch.optim.Adam(groups, lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)

    def configure_gradient_clipping(self, optimizer: torch.optim.Optimizer, gradient_clip_val: float | None = None,
                                    gradient_clip_algorithm: str | None = None) -> None:
        """Clip each parameter group on its own (e.g. a head and a fine-tuned backbone: one norm over
        both would let the backbone's large gradients shrink the head's updates). One group: Lightning's clipping."""
        if len(optimizer.param_groups) == 1:
            super().configure_gradient_clipping(optimizer, gradient_clip_val, gradient_clip_algorithm)
            return
        if not gradient_clip_val:
            return
        for group in optimizer.param_groups:
            if gradient_clip_algorithm == "value":
                torch.nn.utils.clip_grad_value_(group["params"], float(gradient_clip_val))
            else:
                torch.nn.utils.clip_grad_norm_(group["params"], float(gradient_clip_val))
