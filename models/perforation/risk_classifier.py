"""LightningModule of a risk-level classifier on front-end feature histories: the neural comparison
the perforation paper did not have. Same features, labels and class weights as the SVM."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn
from torchmetrics.classification import MulticlassRecall

from core.errors import ConfigError
from models.decision_cut import best_class_offsets
from models.recurrent import RecurrentNet
from models.registry import NETS
from models.task import TaskModule


@NETS.register("risk_gru")
def risk_gru(input_size: int, hidden_size: int = 32, fc_sizes=(32,), n_classes: int = 3, **_) -> RecurrentNet:
    """GRU over a short history of front-end features -> risk-level logits (B, n_classes)."""
    return RecurrentNet(input_size, "gru", hidden_size, tuple(fc_sizes), n_outputs=n_classes)


class RiskClassifierModule(TaskModule):
    """Batch dict: x (B, L, F) raw front-end features, y (B,) levels. Output: logits (B, n_classes).
    ``columns``: the n_features columns of x the network reads (None: the first n_features, as in a
    checkpoint written before the front end grew columns). Cross-entropy with ``class_weight``;
    features standardised by buffers fit on the training fold."""

    def __init__(self, net: str, net_kwargs: dict[str, Any], n_features: int, n_classes: int = 3, class_weight: list[float] | None = None,
                 lr: float = 1e-3, weight_decay: float = 0.0, task: dict[str, Any] | None = None, front_end: dict[str, Any] | None = None,
                 columns: list[int] | None = None) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.columns = list(range(n_features)) if columns is None else [int(c) for c in columns]
        if len(self.columns) != n_features:
            raise ConfigError(f"columns {self.columns} name {len(self.columns)} features, n_features is {n_features}")
        self.net: nn.Module = NETS.build(net, input_size=n_features, n_classes=n_classes, **dict(net_kwargs))
        self.add_normalizer("feat", n_features)
        self.register_buffer("class_weight", torch.tensor(class_weight or [1.0] * n_classes, dtype=torch.float32))
        # level = argmax(log_softmax + class_offsets): zeros (the plain argmax) until tune_decision sets them on validation
        self.register_buffer("class_offsets", torch.zeros(n_classes))
        self.val_recall = MulticlassRecall(num_classes=n_classes, average="macro")

    def set_normalizer(self, mean: np.ndarray, std: np.ndarray) -> None:
        """Feature statistics (n_features,) of the training fold."""
        self.set_normalizer_stats("feat", mean, std)

    def select(self, x: torch.Tensor) -> torch.Tensor:
        """(..., F) front-end rows -> (..., n_features) the columns this network reads."""
        return x[..., self.columns]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, L, F) raw front-end rows (or (B, L, n_features) already selected) -> logits."""
        if x.shape[-1] != len(self.columns):
            x = self.select(x)
        return self.net(self.normalize("feat", x))

    def _loss(self, logits: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        return nn.functional.cross_entropy(logits, y.long(), weight=self.class_weight)

    def batch_loss(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        logits = self(batch["x"])
        return self._loss(logits, batch["y"]), logits

    def update_val_metrics(self, batch: dict, logits: torch.Tensor) -> dict[str, MulticlassRecall]:
        self.val_recall.update(logits.argmax(-1), batch["y"].long())
        return {"val_balanced_accuracy": self.val_recall}

    def levels(self, logits: torch.Tensor) -> torch.Tensor:
        """(B, n_classes) logits -> (B,) levels at the tuned class offsets."""
        return (torch.log_softmax(logits, -1) + self.class_offsets).argmax(-1)

    def tune_decision(self, dm: Any) -> dict[str, float]:
        """Offsets of the levels' log-probabilities with the best balanced accuracy on the validation
        windows (``best_class_offsets``, the multi-class analogue of a tuned cut)."""
        lp, ys = [], []
        for batch in dm.val_dataloader():
            lp.append(torch.log_softmax(self(batch["x"]), -1))
            ys.append(batch["y"])
        y = torch.cat(ys).numpy().astype(int)
        if len(np.unique(y)) < 2:
            return {}
        offsets, score = best_class_offsets(torch.cat(lp).numpy(), y)
        self.class_offsets.copy_(torch.as_tensor(offsets, dtype=torch.float32))
        return {**{f"offset_{i}": float(o) for i, o in enumerate(offsets)}, "val_balanced_accuracy_at_offsets": score}

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        logits = self(batch["x"])
        return {"pred": self.levels(logits), "prob": torch.softmax(logits, -1), "y": batch["y"].long(), "rec": batch["rec"], "t": batch["t"]}

