"""LightningModule of a binary early-warning classifier over force-history windows.

Wraps any network of ``NETS``: trainable ones see standardised features (statistics of the fold's
training recordings, kept as buffers so checkpoints carry them); the baselines see raw mN. The step,
logging and optimiser are ``TaskModule``'s.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn
from torchmetrics.classification import BinaryAUROC

import models.scleral.baselines  # noqa: F401  (registers the baselines)
import models.scleral.networks  # noqa: F401  (registers the recurrent networks)
from models.decision_cut import best_f1_cut
from models.registry import NETS
from models.task import TaskModule


class WarningModule(TaskModule):
    """Batch dict: x (B, L, C) raw features, y (B,) labels in {0, 1}. Output: logits (B,). The
    warning is ``prob > decision_cut`` (a buffer: 0.5 until ``tune_decision`` sets it on validation).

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
        self.add_normalizer("feat", n_features)
        self.register_buffer("decision_cut", torch.tensor(0.5))   # warning: prob > cut (tuned on validation after fitting)
        self.val_auroc = BinaryAUROC()

    @property
    def trainable(self) -> bool:
        return bool(getattr(self.net, "trainable", True))

    def set_normalizer(self, mean: np.ndarray, std: np.ndarray) -> None:
        """Feature statistics (n_features,) of the training recordings."""
        self.set_normalizer_stats("feat", mean, std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if getattr(self.net, "uses_raw_input", False):
            return self.net(x)
        return self.net(self.normalize("feat", x))

    def _loss(self, logits: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        pw = None if self.hparams.pos_weight is None else torch.tensor(float(self.hparams.pos_weight), device=logits.device)
        return nn.functional.binary_cross_entropy_with_logits(logits, y, pos_weight=pw)

    def batch_loss(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        logits = self(batch["x"])
        return self._loss(logits, batch["y"]), logits

    def update_val_metrics(self, batch: dict, logits: torch.Tensor) -> dict[str, BinaryAUROC]:
        self.val_auroc.update(torch.sigmoid(logits), batch["y"].long())
        return {"val_auroc": self.val_auroc}

    def validation_usable(self, dm: Any) -> bool:
        """Both classes among the validation windows (without a dangerous window the F1, the AUROC and
        the tuned cut are undefined and the best checkpoint is arbitrary)."""
        labels = [b["y"] for b in dm.val_dataloader()]
        return bool(labels) and len(torch.unique(torch.cat(labels))) >= 2

    def tune_decision(self, dm: Any) -> dict[str, float]:
        """The probability cut with the best window F1 on the validation windows (``best_f1_cut``, the
        code that tunes the force baselines' alarm level); a baseline keeps its own level (cut 0.5)."""
        if not self.trainable:
            return {}
        probs, ys = [], []
        for batch in dm.val_dataloader():
            probs.append(torch.sigmoid(self(batch["x"])))
            ys.append(batch["y"])
        cut, f1 = best_f1_cut(torch.cat(probs).numpy(), torch.cat(ys).numpy().astype(int))
        self.decision_cut.fill_(cut)
        return {"cut": cut, "val_f1_at_cut": f1}

    def score(self, x: torch.Tensor) -> torch.Tensor:
        """(B,) decision statistic: the net's own (mN for the force baselines) or the probability."""
        if hasattr(self.net, "score"):
            return self.net.score(x)
        return torch.sigmoid(self(x))

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        x = batch["x"]
        prob = torch.sigmoid(self(x))
        score = self.net.score(x) if hasattr(self.net, "score") else prob
        return {"prob": prob, "score": score, "y": batch["y"], "rec": batch["rec"], "t": batch["t"]}

