"""The palpation paper's network (Fig. 3): backbone features of each frame and the two IMUs (through
a two-layer network) projected to a common space and concatenated, a temporal model
(none | lstm | bilstm | gru), the tissue's Young's modulus joined before the last layer, output Fz
or Fx, Fy, Fz at every time step. An ablation variant is built without the removed input."""

from __future__ import annotations

import torch
from torch import nn

TEMPORAL = ("none", "lstm", "bilstm", "gru")


class PalpationNet(nn.Module):
    """Inputs (B, T, D) video features or None, (B, T, 18) IMU or None, (B,) modulus or None ->
    (B, T, n_out) forces."""

    def __init__(self, video_dim: int, imu_dim: int, use_modulus: bool, temporal: str = "bilstm", hidden: int = 16,
                 proj: int = 32, n_out: int = 1, dropout: float = 0.1) -> None:
        super().__init__()
        if not video_dim and not imu_dim:
            raise ValueError("the network needs video or IMU input (both are removed)")
        if temporal not in TEMPORAL:
            raise KeyError(f"unknown temporal model '{temporal}'; valid: {', '.join(TEMPORAL)}")
        # dropout on the projected features (on the 1-4k backbone features it costs more than the network)
        self.video = nn.Sequential(nn.Linear(video_dim, proj), nn.ReLU(), nn.Dropout(dropout)) if video_dim else None
        self.imu = nn.Sequential(nn.Linear(imu_dim, proj), nn.ReLU(), nn.Linear(proj, proj), nn.ReLU()) if imu_dim else None
        width = proj * (int(bool(video_dim)) + int(bool(imu_dim)))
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

    def forward(self, video: torch.Tensor | None, imu: torch.Tensor | None, modulus: torch.Tensor | None) -> torch.Tensor:
        parts = []
        if self.video is not None:
            parts.append(self.video(video))
        if self.imu is not None:
            parts.append(self.imu(imu))
        h = torch.cat(parts, dim=-1)
        h = self.temporal(h) if self.temporal_kind == "none" else self.temporal(h)[0]
        if self.use_modulus:
            h = torch.cat([h, modulus[:, None, None].expand(-1, h.shape[1], 1)], dim=-1)
        return self.head(h)
