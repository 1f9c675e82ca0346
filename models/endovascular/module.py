"""Lightning modules of the endovascular family on ``models.task.TaskModule``: cross-entropy, Adam
with the paper's learning-rate schedule (0.005 decayed by x0.909 per training step down to 1e-4,
which it reaches after 42 steps; ``lr_interval='epoch'`` decays per epoch instead),
``predict_step`` giving the predicted class, the probabilities and the sample's provenance.

``ActionModule``: batch ``image`` (B, 1, H, W) in [0, 1], ``y`` (B,) action index.
``ForceModeModule``: batch ``window`` (B, M) force in N (standardised inside by buffers fitted on the
training windows), ``y`` (B,) 0 normal / 1 abnormal; optional class weights.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn
from torchmetrics import MeanMetric
from torchmetrics.classification import MulticlassAccuracy, MulticlassRecall

from core.errors import ConfigError
from models.decision_cut import best_balanced_cut
from models.endovascular.networks import ActionNet, ForceModeNet
from models.task import TaskModule


def paper_lr(step: int, lr: float, decay: float, min_lr: float) -> float:
    """Learning rate at ``step`` (0-based): ``max(lr * decay**step, min_lr)``."""
    return max(float(lr) * float(decay) ** int(step), float(min_lr))


class _ClassifierModule(TaskModule):
    """The shared part: CE loss with optional class weights, the decayed Adam, predictions."""

    input_key = ""
    n_classes = 0

    def _setup_common(self, class_weight: Sequence[float] | None) -> None:
        self.register_buffer("class_weight", torch.tensor(list(class_weight) if class_weight else [1.0] * self.n_classes, dtype=torch.float32))
        self.val_recall = MulticlassRecall(num_classes=self.n_classes, average="macro")
        self.val_acc = MulticlassAccuracy(num_classes=self.n_classes, average="micro")
        self.val_weighted_loss = MeanMetric()

    def validation_step(self, batch: dict, batch_idx: int) -> None:
        """``val_loss``: the class-weighted cross-entropy of the whole validation epoch, sum(w_y nll) /
        sum(w_y) over every window (a mean of per-batch weighted means, the default, lets the many
        batches without a rare class outweigh the few with it: the force-mode network's validation
        loss then rose from epoch 0 and early stopping kept a one-epoch model)."""
        logits = self(batch[self.input_key])
        y = batch["y"].long()
        self.val_weighted_loss.update(nn.functional.cross_entropy(logits, y, reduction="none"), self.class_weight[y])
        self.log("val_loss", self.val_weighted_loss, on_epoch=True, prog_bar=True, batch_size=len(y))
        for name, metric in self.update_val_metrics(batch, logits).items():
            self.log(name, metric, on_epoch=True, batch_size=len(y))

    def batch_loss(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        logits = self(batch[self.input_key])
        return nn.functional.cross_entropy(logits, batch["y"].long(), weight=self.class_weight), logits

    def update_val_metrics(self, batch: dict, logits: torch.Tensor) -> dict:
        pred, y = logits.argmax(-1), batch["y"].long()
        self.val_recall.update(pred, y)
        self.val_acc.update(pred, y)
        return {"val_balanced_accuracy": self.val_recall, "val_accuracy": self.val_acc}

    def validation_usable(self, dm) -> bool:
        """At least two classes among the validation labels (a validation split of normal windows only
        makes a constant 'normal' the best checkpoint at epoch 0)."""
        labels = [b["y"] for b in dm.val_dataloader()]
        return bool(labels) and len(torch.unique(torch.cat(labels))) >= 2

    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """Softmax over the classes, (B, n_classes)."""
        return torch.softmax(self(x), -1)

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        prob = self.probabilities(batch[self.input_key])
        out = {"pred": prob.argmax(-1), "prob": prob, "y": batch["y"].long()}
        out.update({k: batch[k] for k in ("rec", "step") if k in batch})
        return out

    def configure_optimizers(self):
        opt = torch.optim.Adam(self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay)
        h = self.hparams
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: paper_lr(s, h.lr, h.lr_decay, h.min_lr) / h.lr)
        interval = str(getattr(h, "lr_interval", "step"))
        if interval not in ("step", "epoch"):
            raise ConfigError(f"lr_interval must be 'step' (the paper) or 'epoch', got '{interval}'")
        return {"optimizer": opt, "lr_scheduler": {"scheduler": sched, "interval": interval}}


class ActionModule(_ClassifierModule):
    """The action probability estimator (``ActionNet``) trained with cross-entropy."""

    input_key = "image"

    def __init__(self, input_hw: Sequence[int] = (64, 64), channels: Sequence[int] = (8, 8, 16, 16, 16, 32, 32, 32), hidden: int = 64,
                 n_actions: int = 5, dropout: float = 0.0, lr: float = 5e-3, lr_decay: float = 0.909, min_lr: float = 1e-4,
                 weight_decay: float = 0.0, class_weight: Sequence[float] | None = None, lr_interval: str = "step") -> None:
        self.n_classes = int(n_actions)
        super().__init__()
        self.save_hyperparameters(logger=False)  # two stages share a fold run: the resolved config holds these
        self.net = ActionNet(tuple(input_hw), tuple(channels), hidden, n_actions, dropout)
        self._setup_common(class_weight)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        return self.net(image)


class ForceModeModule(_ClassifierModule):
    """The force-mode recogniser (``ForceModeNet``); force standardised by the training windows' statistics."""

    input_key = "window"

    def __init__(self, window: int = 50, channels: Sequence[int] = (8, 16), kernel: int = 5, fc: Sequence[int] = (32, 16),
                 lr: float = 5e-3, lr_decay: float = 0.909, min_lr: float = 1e-4, weight_decay: float = 0.0,
                 class_weight: Sequence[float] | None = None, lr_interval: str = "step") -> None:
        self.n_classes = 2
        super().__init__()
        self.save_hyperparameters(logger=False)
        self.net = ForceModeNet(window, tuple(channels), kernel, tuple(fc), 2)
        self.add_normalizer("force", 1)
        self.register_buffer("decision_cut", torch.tensor(0.0))   # abnormal: logit margin >= cut (0: P >= 0.5; tuned after fitting)
        self._setup_common(class_weight)

    def set_force_stats(self, mean: float, std: float) -> None:
        """Mean and SD (N) of the training windows' force values."""
        self.set_normalizer_stats("force", np.array([mean]), np.array([max(float(std), 1e-6)]))

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        """(B, M) force in N -> (B, 2) logits."""
        return self.net((window - self.force_mean) / self.force_std)

    @staticmethod
    def margin(logits: torch.Tensor) -> torch.Tensor:
        """(B, 2) logits -> (B,) log-odds of abnormal (monotone in P(abnormal), and unlike it never saturates in float32)."""
        return logits[:, 1] - logits[:, 0]

    def modes(self, window: torch.Tensor) -> torch.Tensor:
        """(B, M) force in N -> (B,) 0 normal / 1 abnormal at the tuned cut on the log-odds."""
        return (self.margin(self(window)) >= self.decision_cut).long()

    def tune_decision(self, dm) -> dict[str, float]:
        """The cut on the log-odds of abnormal with the best balanced accuracy (``best_balanced_cut``: the code that
        fits the force-threshold baseline's level) on the validation windows; when they hold one
        mode only (abnormal windows are rare and a fold has few validation demonstrations), on the
        training windows, where the threshold baseline fits its level (``decision.source``: 1
        validation, 0 training)."""
        p, y = self._p_abnormal(dm.val_dataloader())
        source = 1.0
        if len(np.unique(y)) < 2 and hasattr(dm, "train_windows"):
            p, y = self._p_abnormal(dm.train_windows())
            source = 0.0
        cut, score = best_balanced_cut(p, y)
        if not np.isfinite(cut):   # one class only: keep the plain argmax
            return {}
        self.decision_cut.fill_(cut)
        return {"cut": cut, "balanced_accuracy_at_cut": score, "source": source}

    def _p_abnormal(self, batches) -> tuple[np.ndarray, np.ndarray]:
        probs, ys = [torch.zeros(0)], [torch.zeros(0)]
        for batch in batches:
            probs.append(self.margin(self(batch["window"])))
            ys.append(batch["y"].float())
        return torch.cat(probs).numpy(), torch.cat(ys).numpy().astype(int)

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        out = super().predict_step(batch, batch_idx)
        out["pred"] = self.modes(batch["window"])
        return out
