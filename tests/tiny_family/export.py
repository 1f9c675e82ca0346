"""The tiny family's exporter: the stage-1 network of a fold (``encoder/best.ckpt``) as x (B, 1) -> y (B,)."""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import DictConfig
from torch import nn

from models.checkpoint_io import load_lightning
from pipelines.export import ExportSpec

from .models import TinyNet


class Predictor(nn.Module):
    """The network alone (a plain module: the tracer reads no Lightning trainer state)."""

    def __init__(self, net: nn.Module) -> None:
        super().__init__()
        self.net = net

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)


def export_specs(checkpoint: Path, cfg: DictConfig) -> list[ExportSpec]:
    net = Predictor(load_lightning(TinyNet, checkpoint).net).eval()
    x = torch.linspace(-2, 2, 5).unsqueeze(-1)
    return [ExportSpec(name="encoder", module=net, inputs={"x": x}, outputs=["y"], dynamic_axes={"x": {0: "batch"}, "y": {0: "batch"}},
                       manifest={"units": {"x": "a.u.", "y": "a.u."}})]
