"""A vision backbone as a trainable frame encoder for end-to-end fine-tuning (``model.finetune``):
frames (B, T, 3, H, W) uint8 -> features (B, T, D), resized and ImageNet-normalised exactly as the
feature cache encodes them, so a fine-tuned model starts from the frozen one."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F
from torch.utils.checkpoint import checkpoint

IMAGENET_MEAN = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
IMAGENET_STD = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)


def center_per_recording(feats: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B, T, D) features less each sequence's mean over its valid steps (``mask`` (B, T))."""
    m = mask.unsqueeze(-1).to(feats.dtype)
    mean = (feats * m).sum(1, keepdim=True) / m.sum(1, keepdim=True).clamp_min(1.0)
    return feats - mean


class VideoEncoder(nn.Module):
    """The backbone, kept in eval mode while its weights train: BatchNorm keeps its running
    statistics (a batch holds the correlated frames of a few recordings) and dropout stays off, so
    activation checkpointing recomputes exactly what the forward pass computed.

    ``chunk`` frames go through the backbone per call; with ``checkpointing`` each chunk's
    activations are recomputed in the backward pass instead of stored (memory of one chunk)."""

    def __init__(self, backbone: nn.Module, input_size: int, chunk: int = 64, checkpointing: bool = True) -> None:
        super().__init__()
        self.backbone = backbone.eval()
        self.input_size, self.chunk, self.checkpointing = int(input_size), max(1, int(chunk)), bool(checkpointing)
        self.register_buffer("mean", IMAGENET_MEAN.clone(), persistent=False)
        self.register_buffer("std", IMAGENET_STD.clone(), persistent=False)

    def train(self, mode: bool = True) -> VideoEncoder:
        super().train(mode)
        self.backbone.eval()
        return self

    def _encode(self, x: torch.Tensor) -> torch.Tensor:
        x = x.float() / 255.0
        if x.shape[-1] != self.input_size or x.shape[-2] != self.input_size:
            x = F.interpolate(x, size=(self.input_size, self.input_size), mode="bilinear", align_corners=False)
        return self.backbone((x - self.mean) / self.std)

    def forward(self, frames: torch.Tensor) -> torch.Tensor:
        B, T = frames.shape[:2]
        flat = frames.reshape(B * T, *frames.shape[2:])
        out = []
        for i in range(0, len(flat), self.chunk):
            x = flat[i : i + self.chunk]
            if self.checkpointing and torch.is_grad_enabled():
                out.append(checkpoint(self._encode, x, use_reentrant=False))
            else:
                out.append(self._encode(x))
        return torch.cat(out).reshape(B, T, -1)
