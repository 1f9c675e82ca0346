"""LightningModule of a risk-level classifier on front-end feature histories: the neural comparison
the perforation paper did not have. Same features, labels and class weights as the SVM."""

from __future__ import annotations

from typing import Any

import lightning as L
import numpy as np
import torch
from torch import nn
from torchmetrics.classification import MulticlassRecall

import models.recurrent  # noqa: F401  (registers the networks)
from models.registry import NETS


class RiskClassifierModule(L.LightningModule):
    """Batch dict: x (B, L, 6) raw features, y (B,) levels. Output: logits (B, n_classes).
    Cross-entropy with ``class_weight``; features standardised by buffers fit on the training fold."""

    trainable = True

    def __init__(self, net: str, net_kwargs: dict[str, Any], n_features: int, n_classes: int = 3, class_weight: list[float] | None = None,
                 lr: float = 1e-3, weight_decay: float = 0.0, task: dict[str, Any] | None = None, front_end: dict[str, Any] | None = None) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.net: nn.Module = NETS.build(net, input_size=n_features, n_classes=n_classes, **dict(net_kwargs))
        self.register_buffer("feat_mean", torch.zeros(n_features))
        self.register_buffer("feat_std", torch.ones(n_features))
        self.register_buffer("class_weight", torch.tensor(class_weight or [1.0] * n_classes, dtype=torch.float32))
        self.val_recall = MulticlassRecall(num_classes=n_classes, average="macro")

    def set_normalizer(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.feat_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.feat_std.copy_(torch.as_tensor(std, dtype=torch.float32))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net((x - self.feat_mean) / self.feat_std)

    def _loss(self, logits: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return nn.functional.cross_entropy(logits, y.long(), weight=self.class_weight)

    def training_step(self, batch: dict, batch_idx: int) -> torch.Tensor:
        loss = self._loss(self(batch["x"]), batch["y"])
        self.log("train_loss", loss, on_step=False, on_epoch=True, prog_bar=True, batch_size=len(batch["y"]), sync_dist=True)
        return loss

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        logits = self(batch["x"])
        self.log("val_loss", self._loss(logits, batch["y"]), on_epoch=True, prog_bar=True, batch_size=len(batch["y"]), sync_dist=True)
        self.val_recall.update(logits.argmax(-1), batch["y"].long())
        self.log("val_balanced_accuracy", self.val_recall, on_epoch=True, batch_size=len(batch["y"]))

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        logits = self(batch["x"])
        return {"pred": logits.argmax(-1), "prob": torch.softmax(logits, -1), "y": batch["y"].long(), "rec": batch["rec"], "t": batch["t"]}

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
