"""Warning baselines that need no training: instantaneous threshold (condition C1) and a Kalman
constant-velocity forecaster. Both read raw force features (B, L, C) in mN, channel 2 = |F|."""

from __future__ import annotations

import torch
from torch import nn

from models.registry import NETS


class InstantThresholdNet(nn.Module):
    """Warn when the current |F| exceeds the threshold: logit = (|F_t| - threshold) / scale."""

    uses_raw_input = True
    trainable = False

    def __init__(self, threshold_mN: float = 160.0, scale_mN: float = 5.0, magnitude_channel: int = 2) -> None:
        super().__init__()
        self.threshold, self.scale, self.channel = threshold_mN, scale_mN, magnitude_channel

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x[:, -1, self.channel] - self.threshold) / self.scale


class KalmanForecastNet(nn.Module):
    """Constant-velocity Kalman filter over the window's |F|, then linear extrapolation over the
    horizon; logit = gain * (predicted fraction above threshold - label fraction), so the decision
    (logit > 0) is the labelling rule applied to the forecast.

    ``step_s``: seconds between window steps; ``accel_psd``: white-acceleration PSD (mN^2/s^3);
    ``meas_var``: measurement variance (mN^2); ``horizon_samples`` at ``sample_rate_hz``.
    """

    uses_raw_input = True
    trainable = False

    def __init__(
        self, threshold_mN: float, fraction: float, horizon_samples: int, sample_rate_hz: float, step_s: float,
        accel_psd: float = 1.0e4, meas_var: float = 9.0, gain: float = 50.0, magnitude_channel: int = 2,
    ) -> None:
        super().__init__()
        self.threshold, self.fraction, self.gain, self.channel = threshold_mN, fraction, gain, magnitude_channel
        dt = step_s
        self.register_buffer("A", torch.tensor([[1.0, dt], [0.0, 1.0]]))
        self.register_buffer("Q", accel_psd * torch.tensor([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]))
        self.meas_var = meas_var
        self.register_buffer("tau", torch.arange(1, horizon_samples + 1, dtype=torch.float32) / sample_rate_hz)

    def filter(self, z: torch.Tensor) -> torch.Tensor:
        """Forward Kalman filter of (B, L) measurements -> (B, 2) final state [f, f_dot]."""
        b = z.shape[0]
        x = torch.stack([z[:, 0], torch.zeros_like(z[:, 0])], dim=1)
        P = torch.diag(torch.tensor([self.meas_var, 1e4], device=z.device)).expand(b, 2, 2).clone()
        A, Q = self.A, self.Q
        for k in range(1, z.shape[1]):
            x = x @ A.T
            P = A @ P @ A.T + Q
            s = P[:, 0, 0] + self.meas_var
            K = P[:, :, 0] / s[:, None]
            x = x + K * (z[:, k] - x[:, 0])[:, None]
            P = P - K[:, :, None] * P[:, 0:1, :]
        return x

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        state = self.filter(x[:, :, self.channel].float())
        path = state[:, :1] + state[:, 1:2] * self.tau[None, :]
        frac = (path > self.threshold).float().mean(dim=1)
        return self.gain * (frac - self.fraction)


@NETS.register("instant_threshold")
def instant_threshold(threshold_mN: float = 160.0, scale_mN: float = 5.0, **_) -> InstantThresholdNet:
    return InstantThresholdNet(threshold_mN, scale_mN)


@NETS.register("kalman_forecast")
def kalman_forecast(
    threshold_mN: float, fraction: float, horizon_samples: int, sample_rate_hz: float, step_s: float,
    accel_psd: float = 1.0e4, meas_var: float = 9.0, **_,
) -> KalmanForecastNet:
    return KalmanForecastNet(threshold_mN, fraction, horizon_samples, sample_rate_hz, step_s, accel_psd, meas_var)
