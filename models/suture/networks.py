"""The suture family's networks besides the encoder: the temporal head of the proposed network
(Fig. 5), the head of comparison network 1 (no LSTM) and the small CNN of comparison network 3."""

from __future__ import annotations

import torch
from torch import nn


def mlp(sizes: list[int], dropout: float = 0.0) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(sizes[:-1], sizes[1:], strict=True):
        layers += [nn.Linear(a, b), nn.ReLU(inplace=True)] + ([nn.Dropout(dropout)] if dropout else [])
    return nn.Sequential(*layers)


class TemporalHead(nn.Module):
    """(B, T, D) per-step features (image features + tool position) -> FC ``fc`` (the paper: 1056 /
    512 / 128) -> Z (B, T, 128) -> LSTM ``lstm[0]`` -> LSTM ``lstm[1]`` (32, 16) -> FC -> (B,) force at
    the last step. ``lstm=()`` is comparison network 1: the FC stack and a linear output per step."""

    def __init__(self, in_dim: int, fc: tuple[int, ...] = (1056, 512, 128), lstm: tuple[int, ...] = (32, 16), dropout: float = 0.0) -> None:
        super().__init__()
        self.fc = mlp([in_dim, *fc], dropout)
        self.lstms = nn.ModuleList()
        width = fc[-1] if fc else in_dim
        for h in lstm:
            self.lstms.append(nn.LSTM(width, h, batch_first=True))
            width = h
        self.out = nn.Linear(width, 1)

    def from_steps(self, z: torch.Tensor) -> torch.Tensor:
        """(B, T, fc[-1]) per-step FC outputs Z -> (B,) force at the last step."""
        for lstm in self.lstms:
            z, _ = lstm(z)
        return self.out(z[:, -1]).squeeze(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.from_steps(self.fc(x))


class SmallCNN(nn.Module):
    """Comparison network 3: (B, 3, H, W) in [-1, 1] -> four conv (3 x 3) -> BN -> ReLU -> max-pool
    stages (``channels``), global average pooling, FC -> (B,) force. ``features`` gives the pooled vector."""

    def __init__(self, channels: tuple[int, ...] = (16, 32, 64, 64), hidden: int = 64) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        cin = 3
        for c in channels:
            layers += [nn.Conv2d(cin, c, 3, padding=1, bias=False), nn.BatchNorm2d(c), nn.ReLU(inplace=True), nn.MaxPool2d(2)]
            cin = c
        self.body = nn.Sequential(*layers)
        self.feature_dim = cin
        self.head = nn.Sequential(nn.Linear(cin, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 1))

    def features(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x).mean((2, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.features(x)).squeeze(-1)
