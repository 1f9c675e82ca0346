"""Graph of the palpation force estimator for export (TorchScript / ONNX): the network on the inputs it
uses, each standardised inside the graph by the training statistics."""

from __future__ import annotations

import torch
from torch import nn

from core.errors import UnknownNameError
from models.palpation.net import PalpationNet

INPUT_ORDER = ("video", "imu", "kinematics", "modulus")


class PalpationGraph(nn.Module):
    """``forward(*inputs)`` with the inputs of ``names`` (a subset of ``INPUT_ORDER``, in that order):
    ``video`` (B, T, D) backbone features, ``imu`` (B, T, 18), ``kinematics`` (B, T, K), ``modulus``
    (B,) kPa, all raw float32 -> ``force`` (B, T, n_out) N. ``stats``: name -> (mean, std) of the
    training recordings; ``stats["target"]``, when given, undoes the target standardisation (the net's
    output in SD units -> N). A network on the modulus alone needs T: give it ``steps``."""

    def __init__(self, net: PalpationNet, names: list[str], stats: dict[str, tuple[torch.Tensor, torch.Tensor]], steps: int | None = None) -> None:
        super().__init__()
        unknown = [n for n in names if n not in INPUT_ORDER]
        if unknown:
            raise UnknownNameError(f"unknown palpation input '{unknown[0]}'; valid: {', '.join(INPUT_ORDER)}")
        self.net, self.names, self.steps = net, [n for n in INPUT_ORDER if n in names], steps
        for n in self.names:
            mean, std = stats[n]
            self.register_buffer(f"{n}_mean", mean.detach().float().clone())
            self.register_buffer(f"{n}_std", std.detach().float().clone())
        self.has_target = "target" in stats
        if self.has_target:
            self.register_buffer("target_mean", stats["target"][0].detach().float().clone())
            self.register_buffer("target_std", stats["target"][1].detach().float().clone())

    def forward(self, *inputs: torch.Tensor) -> torch.Tensor:
        x = {n: (v - getattr(self, f"{n}_mean")) / getattr(self, f"{n}_std") for n, v in zip(self.names, inputs, strict=True)}
        out = self.net(x.get("video"), x.get("imu"), x.get("modulus"), x.get("kinematics"), steps=self.steps)
        return out * self.target_std + self.target_mean if self.has_target else out
