"""The palpation paper's network (Fig. 3): backbone features of each frame and the two IMUs (through
a two-layer network) projected to a common space and concatenated, a temporal model
(none | lstm | bilstm | gru), the tissue's Young's modulus joined before the last layer, output Fz
or Fx, Fy, Fz at every time step. A robot's tool kinematics (any K channels) has its own two-layer
branch beside the IMU one. A variant is built without the removed inputs: any non-empty subset of
video / IMU / kinematics / modulus (modulus alone: the temporal model sees a constant input)."""

from __future__ import annotations

import torch
from torch import nn

from core.errors import ConfigError, UnknownNameError

TEMPORAL = ("none", "lstm", "bilstm", "gru")


class PalpationNet(nn.Module):
    """Inputs (B, T, D) video features or None, (B, T, 18) IMU or None, (B,) modulus or None,
    (B, T, K) kinematics or None -> (B, T, n_out) forces."""

    def __init__(self, video_dim: int, imu_dim: int, use_modulus: bool, temporal: str = "bilstm", hidden: int = 16,
                 proj: int = 32, n_out: int = 1, dropout: float = 0.1, kin_dim: int = 0) -> None:
        super().__init__()
        if not video_dim and not imu_dim and not kin_dim and not use_modulus:
            raise ConfigError("the network needs at least one input (video, IMU, kinematics or the modulus); all are removed")
        if temporal not in TEMPORAL:
            raise UnknownNameError(f"unknown temporal model '{temporal}'; valid: {', '.join(TEMPORAL)}")
        # dropout on the projected features (on the 1-4k backbone features it costs more than the network)
        self.video = nn.Sequential(nn.Linear(video_dim, proj), nn.ReLU(), nn.Dropout(dropout)) if video_dim else None
        self.imu = nn.Sequential(nn.Linear(imu_dim, proj), nn.ReLU(), nn.Linear(proj, proj), nn.ReLU()) if imu_dim else None
        self.kin = nn.Sequential(nn.Linear(kin_dim, proj), nn.ReLU(), nn.Linear(proj, proj), nn.ReLU()) if kin_dim else None
        width = proj * (int(bool(video_dim)) + int(bool(imu_dim)) + int(bool(kin_dim))) or 1   # 1: a constant input
        self.temporal_kind = temporal
        if temporal == "none":
            self.temporal = nn.Sequential(nn.Linear(width, hidden), nn.ReLU())
            t_out = hidden
        else:
            cell = nn.GRU if temporal == "gru" else nn.LSTM
            self.temporal = cell(width, hidden, batch_first=True, bidirectional=temporal == "bilstm")
            t_out = hidden * (2 if temporal == "bilstm" else 1)
        self.use_modulus = use_modulus
        self.head = nn.Linear(t_out + int(use_modulus), n_out)

    def forward(self, video: torch.Tensor | None, imu: torch.Tensor | None, modulus: torch.Tensor | None,
                kinematics: torch.Tensor | None = None, steps: int | None = None) -> torch.Tensor:
        """``steps``: T, needed only when the modulus is the sole input."""
        parts = []
        if self.video is not None:
            parts.append(self.video(video))
        if self.imu is not None:
            parts.append(self.imu(imu))
        if self.kin is not None:
            parts.append(self.kin(kinematics))
        if not parts:  # the modulus alone: a constant step input, the modulus joins before the head
            parts.append(torch.ones(modulus.shape[0], int(steps), 1, device=modulus.device, dtype=modulus.dtype))
        h = torch.cat(parts, dim=-1)
        h = self.temporal(h) if self.temporal_kind == "none" else self.temporal(h)[0]
        if self.use_modulus:
            h = torch.cat([h, modulus[:, None, None].expand(-1, h.shape[1], 1)], dim=-1)
        return self.head(h)
