"""An ImageNet-initialised frame encoder for the suture family (not in the paper): a registry
backbone with offline ImageNet weights (EfficientNet-Lite0 by default) fine-tuned end to end with a
linear force head, beside the paper's light Inception-ResNet-v2 trained from scratch. Frames in
[-1, 1] are mapped to [0, 1], resized to ``input_hw`` and ImageNet-normalised, as every backbone here
is fed; batch-norm statistics stay frozen (``freeze_bn``: the batches hold 10 correlated frames)."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from models.backbones import IMAGENET_MEAN, IMAGENET_STD, build_backbone


class PretrainedFrameEncoder(nn.Module):
    """(B, 3, h, w) in [-1, 1] -> ``features`` (B, D) -> ``forward`` (B,) standardised force."""

    def __init__(self, backbone: str = "efficientnet_lite0", weights: str = "imagenet", input_hw: tuple[int, int] = (96, 128),
                 freeze_bn: bool = True, dropout: float = 0.2) -> None:
        super().__init__()
        self.backbone, spec = build_backbone(str(backbone), str(weights), min(int(v) for v in input_hw))
        self.feature_dim = int(spec.feature_dim)
        self.input_hw, self.freeze_bn = tuple(int(v) for v in input_hw), bool(freeze_bn)
        self.register_buffer("in_mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("in_std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(self.feature_dim, 1))

    def train(self, mode: bool = True) -> "PretrainedFrameEncoder":
        super().train(mode)
        if self.freeze_bn:
            for m in self.backbone.modules():
                if isinstance(m, nn.modules.batchnorm._BatchNorm):
                    m.eval()
        return self

    def features(self, x: torch.Tensor) -> torch.Tensor:
        x = (x + 1.0) / 2.0
        if tuple(x.shape[-2:]) != self.input_hw:
            x = F.interpolate(x, size=self.input_hw, mode="bilinear", align_corners=False)
        return self.backbone((x - self.in_mean) / self.in_std)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x)).squeeze(-1)
