"""LightningModule of the palpation force estimator: MSE over the valid time steps, Adam with
weight decay; input statistics from the training recordings kept as buffers. With ``finetune`` the
backbone is part of the module and trains end to end (its own learning rate and gradient clipping:
a parameter group of ``TaskModule``'s) on the frames."""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from models.palpation.net import PalpationNet
from models.task import TaskModule
from models.video_encoder import VideoEncoder, center_per_recording


class PalpationModule(TaskModule):
    """Forces are predicted in N; with ``standardize_target`` (default) the net works in units of the
    training recordings' force SD around their mean (``TaskModule.add_target_normalizer``).

    Batch dict: video (B, T, D) cached features, or frames (B, T, 3, H, W) uint8 when fine-tuning
    | imu (B, T, 18) | kinematics (B, T, K) | modulus (B,) kPa | y (B, T, n_out) N | mask (B, T).

    ``finetune``: None (frozen backbone, cached features) or {backbone, input_size, lr, chunk,
    checkpointing}; the encoder starts from random weights (seeded) and the caller loads the
    configured ones with ``load_backbone`` (a checkpoint restores the fine-tuned ones)."""

    def __init__(self, video_dim: int, imu_dim: int, use_modulus: bool, temporal: str, hidden: int, proj: int, n_out: int,
                 dropout: float = 0.1, lr: float = 1e-4, weight_decay: float = 1e-4, info: dict[str, Any] | None = None,
                 video_norm: str = "train", finetune: dict[str, Any] | None = None, kin_dim: int = 0,
                 standardize_target: bool = True) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.net = PalpationNet(video_dim, imu_dim, use_modulus, temporal, hidden, proj, n_out, dropout, kin_dim)
        for name, dim in (("video", video_dim), ("imu", imu_dim), ("modulus", 1)):
            self.add_normalizer(name, max(dim, 1))
        if kin_dim:  # only then: checkpoints of models without kinematics keep their keys
            self.add_normalizer("kinematics", kin_dim)
        if standardize_target:  # the net predicts standardised forces; forward returns N
            self.add_target_normalizer(n_out)
        self.encoder: VideoEncoder | None = None
        if finetune and video_dim:
            from models.backbones import build_backbone

            backbone, _ = build_backbone(str(finetune["backbone"]), "none", int(finetune["input_size"]))
            self.encoder = VideoEncoder(backbone, int(finetune["input_size"]), int(finetune.get("chunk", 64)),
                                        bool(finetune.get("checkpointing", True)))

    def load_backbone(self, backbone: torch.nn.Module) -> None:
        """Start the fine-tuned encoder from ``backbone``'s weights (those the feature statistics came from)."""
        if self.encoder is None:
            raise RuntimeError("load_backbone: this module does not fine-tune a backbone (finetune is off or video is removed)")
        self.encoder.backbone.load_state_dict(backbone.state_dict())

    def set_normalizer(self, stats: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        """``{"video" | "imu" | "kinematics" | "modulus" | "target": (mean, std)}`` of the training recordings (any subset)."""
        for name, (mean, std) in stats.items():
            if hasattr(self, f"{name}_mean"):
                self.set_normalizer_stats(name, mean, std)

    def video_features(self, batch: dict) -> torch.Tensor:
        """(B, T, D) features before standardisation: cached, or from the trainable encoder."""
        if self.encoder is None:
            return batch["video"]
        feats = self.encoder(batch["frames"])
        return center_per_recording(feats, batch["mask"]) if self.hparams.video_norm == "recording" else feats

    def forward(self, batch: dict) -> torch.Tensor:
        hp = self.hparams
        video = self.normalize("video", self.video_features(batch)) if hp.video_dim else None
        imu = self.normalize("imu", batch["imu"]) if hp.imu_dim else None
        modulus = self.normalize("modulus", batch["modulus"]) if hp.use_modulus else None
        kin = self.normalize("kinematics", batch["kinematics"]) if hp.get("kin_dim") else None
        return self.from_target_z(self.net(video, imu, modulus, kin, steps=batch["mask"].shape[1]))

    def _loss(self, pred: torch.Tensor, batch: dict) -> torch.Tensor:
        """Masked MSE of the standardised residual (in N² / SD² of the training forces)."""
        m = batch["mask"].unsqueeze(-1).to(pred.dtype)
        return (self.target_z(pred - batch["y"]) ** 2 * m).sum() / (m.sum() * pred.shape[-1]).clamp_min(1.0)

    def batch_loss(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        pred = self(batch)
        return self._loss(pred, batch), pred

    def predict_step(self, batch: dict, batch_idx: int) -> dict[str, torch.Tensor]:
        return {"pred": self(batch), "y": batch["y"], "mask": batch["mask"], "rec": batch["rec"]}

    def param_groups(self) -> list[dict[str, Any]]:
        """The head at ``lr``; with fine-tuning, the backbone encoder at ``finetune.lr`` (each clipped on its own)."""
        groups = [{"params": list(self.net.parameters()), "lr": self.hparams.lr}]
        if self.encoder is not None:
            groups.append({"params": list(self.encoder.parameters()), "lr": float(self.hparams.finetune["lr"])})
        return groups
