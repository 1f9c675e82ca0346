"""Lightning modules of the suture family (L2 loss, Adam; ``TaskModule`` gives the loop).

``FrameForceModule``: an image network -> force per frame (stage 1 with the light
Inception-ResNet-v2, which is also comparison network 2; comparison network 3 with the small CNN).
``WindowForceModule``: the temporal head on windows of frozen features and tool positions (stage 2,
the proposed network; comparison network 1 with ``lstm=()`` and window 1), features and position
(already scaled by the rig's travel) standardised by the training frames' statistics, kept as buffers."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from core.errors import UnknownNameError
from models.suture.inception_resnet import LightInceptionResNetV2
from models.suture.networks import SmallCNN, TemporalHead
from models.suture.pretrained import PretrainedFrameEncoder
from models.task import TaskModule

ENCODERS = ("inception_resnet", "small_cnn", "pretrained")


class FrameForceModule(TaskModule):
    """Batch: image (B, 3, h, w) in [-1, 1], y (B,) N. ``features(image)`` -> (B, feature_dim)."""

    def __init__(self, encoder: str = "inception_resnet", encoder_kwargs: dict[str, Any] | None = None, lr: float = 1e-4,
                 weight_decay: float = 0.0, standardize_target: bool = True, backbone_lr: float | None = None) -> None:
        """``backbone_lr``: with the ``pretrained`` encoder, the learning rate of its ImageNet backbone
        (the head keeps ``lr``); None: ``lr / 10``."""
        super().__init__()
        self.save_hyperparameters(logger=False)  # several stages share a fold run: the resolved config holds these
        if standardize_target:  # the net predicts the tension in SD units of the training frames; forward gives N
            self.add_target_normalizer(1)
        kw = dict(encoder_kwargs or {})
        if encoder == "inception_resnet":
            self.net = LightInceptionResNetV2(**kw)
        elif encoder == "small_cnn":
            self.net = SmallCNN(**kw)
        elif encoder == "pretrained":
            self.net = PretrainedFrameEncoder(**kw)
        else:
            raise UnknownNameError(f"unknown suture encoder '{encoder}'; valid: {', '.join(ENCODERS)}")

    @property
    def feature_dim(self) -> int:
        return int(self.net.feature_dim)

    def features(self, image: torch.Tensor) -> torch.Tensor:
        return self.net.features(image)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 3, h, w) -> (B,) N."""
        return self.from_target_z(self.net(image))

    def batch_loss(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        pred = self(batch["image"])
        return (self.target_z(pred - batch["y"]) ** 2).mean(), pred

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        return {"pred": self(batch["image"]), "y": batch["y"], "rec": batch["rec"], "step": batch["step"]}

    def param_groups(self) -> list[dict[str, Any]]:
        """One group; the ``pretrained`` encoder: its backbone at ``backbone_lr`` (default lr / 10), the head at ``lr``."""
        if self.hparams.encoder != "pretrained":
            return super().param_groups()
        blr = self.hparams.get("backbone_lr") or float(self.hparams.lr) / 10.0
        return [{"params": list(self.net.backbone.parameters()), "lr": float(blr)}, {"params": list(self.net.head.parameters())}]


class WindowForceModule(TaskModule):
    """Batch: frames (U, D [+ position_dim]) features [+ position inputs: the tool position and its
    displacement since the sequence's first frame, 6 values] of the frames the windows cover,
    index (B, T) into them, y (B,) N at each window's last step. The per-step FC stack runs once per
    frame and is gathered into the windows (the same as running it per window step)."""

    def __init__(self, feature_dim: int, use_position: bool = True, fc: tuple[int, ...] = (1056, 512, 128), lstm: tuple[int, ...] = (32, 16),
                 dropout: float = 0.0, lr: float = 1e-4, weight_decay: float = 0.0, position_dim: int = 6,
                 standardize_target: bool = True) -> None:
        super().__init__()
        self.save_hyperparameters(logger=False)  # several stages share a fold run: the resolved config holds these
        in_dim = feature_dim + (position_dim if use_position else 0)
        self.add_normalizer("feat", in_dim)  # features, then the position inputs
        if standardize_target:
            self.add_target_normalizer(1)
        self.head = TemporalHead(in_dim, tuple(fc), tuple(lstm), dropout)

    def set_feature_stats(self, mean: np.ndarray, std: np.ndarray) -> None:
        self.set_normalizer_stats("feat", mean, std)

    def on_fit_start(self) -> None:
        """Standardise by the training frames' feature statistics of the datamodule (``stats()``),
        kept in the checkpoint as buffers."""
        super().on_fit_start()   # the target statistics
        dm = getattr(self.trainer, "datamodule", None)
        if dm is not None and hasattr(dm, "stats"):
            self.set_feature_stats(*dm.stats())

    def forward(self, frames: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        """(U, D [+ position_dim]) per-frame inputs, (B, T) window indices into them -> (B,) force."""
        return self.from_target_z(self.head.from_steps(self.head.fc(self.normalize("feat", frames))[index]))

    def batch_loss(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        pred = self(batch["frames"], batch["index"])
        return (self.target_z(pred - batch["y"]) ** 2).mean(), pred

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        return {"pred": self(batch["frames"], batch["index"]), "y": batch["y"], "rec": batch["rec"], "step": batch["step"]}
