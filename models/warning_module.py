"""LightningModule of a binary early-warning classifier over force-history windows.

Wraps any network of ``NETS``: trainable ones see standardised features (statistics of the fold's
training recordings, kept as buffers so checkpoints carry them); the baselines see raw mN.
"""

from __future__ import annotations

from typing import Any

import lightning as L
import numpy as np
import torch
from torch import nn
from torchmetrics.classification import BinaryAUROC

import models.baselines  # noqa: F401  (registers the baselines)
import models.recurrent  # noqa: F401  (registers the recurrent networks)
from models.registry import NETS


class WarningModule(L.LightningModule):
    """Batch dict: x (B, L, C) raw features, y (B,) labels in {0, 1}. Output: logits (B,).

    ``task`` records what the labels meant (horizon, threshold, window sampling) so that a
    checkpoint can be evaluated or streamed without its training config.
    """

    def __init__(
        self,
        net: str,
        net_kwargs: dict[str, Any],
        n_features: int,
        lr: float = 2e-5,
        weight_decay: float = 0.0,
        pos_weight: float | None = None,
        task: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.save_hyperparameters()
        kwargs = dict(net_kwargs)
        self.net: nn.Module = NETS.build(net, input_size=n_features, **kwargs)
        self.register_buffer("feat_mean", torch.zeros(n_features))
        self.register_buffer("feat_std", torch.ones(n_features))
        self.val_auroc = BinaryAUROC()

    @property
    def trainable(self) -> bool:
        return bool(getattr(self.net, "trainable", True))

    def set_normalizer(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.feat_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.feat_std.copy_(torch.as_tensor(std, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if getattr(self.net, "uses_raw_input", False):
            return self.net(x)
        return self.net((x - self.feat_mean) / self.feat_std)

    def _loss(self, logits: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        pw = None if self.hparams.pos_weight is None else torch.tensor(float(self.hparams.pos_weight), device=logits.device)
        return nn.functional.binary_cross_entropy_with_logits(logits, y, pos_weight=pw)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        loss = self._loss(self(batch["x"]), batch["y"])
        self.log("train_loss", loss, on_step=False, on_epoch=True, prog_bar=True, batch_size=len(batch["y"]), sync_dist=True)
        return loss

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        logits = self(batch["x"])
        self.log("val_loss", self._loss(logits, batch["y"]), on_epoch=True, prog_bar=True, batch_size=len(batch["y"]), sync_dist=True)
        self.val_auroc.update(torch.sigmoid(logits), batch["y"].long())
        self.log("val_auroc", self.val_auroc, on_epoch=True, batch_size=len(batch["y"]))

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        return {"prob": torch.sigmoid(self(batch["x"])), "y": batch["y"], "rec": batch["rec"], "t": batch["t"]}

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
