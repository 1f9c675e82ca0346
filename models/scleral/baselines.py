"""Warning baselines that need no gradient training: the instantaneous threshold on |F| (condition C1,
or with its level tuned on validation), a least-squares linear extrapolation of |F| over the horizon
and a constant-velocity Kalman forecaster. All read raw force features (B, L, C) in mN, channel 2 = |F|.

Each has a decision statistic ``score(x) -> (B,)`` in mN and warns when it exceeds ``level_mN``;
``forward`` returns the logit (score - level) / scale, so prob > 0.5 is the decision. Their free
quantities (the level, the Kalman process noise) are plain constructor arguments: a tuning step
chooses them on validation recordings and builds the net with the chosen values (so a checkpoint
carries them in its hyper-parameters).

The forecasters' statistic: a linear forecast p(tau) = f + f_dot * tau of |F| over the horizon H is
above the level for more than the label's fraction ``frac`` of (t, t + H] exactly when
max(p(frac * H), p((1 - frac) * H)) > level (p is monotone), so ``score`` is that maximum: with
level = the unsafe threshold the decision is the labelling rule applied to the forecast.
"""

from __future__ import annotations

import torch
from torch import nn

from core.errors import ConfigError
from models.registry import NETS


class ForceBaseline(nn.Module):
    """Base of the force baselines: logit = (score - level) / scale."""

    uses_raw_input = True
    trainable = False

    def __init__(self, level_mN: float, scale_mN: float = 5.0, magnitude_channel: int = 2) -> None:
        super().__init__()
        self.level, self.scale, self.channel = float(level_mN), float(scale_mN), magnitude_channel

    def score(self, x: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (self.score(x) - self.level) / self.scale


class InstantThresholdNet(ForceBaseline):
    """Warn when the current |F| exceeds the level: score = |F_t| (mN)."""

    def score(self, x: torch.Tensor) -> torch.Tensor:
        return x[:, -1, self.channel].float()


class _Forecast(ForceBaseline):
    """A linear forecast of |F| (value f, slope f_dot per s) scored over ``horizon_samples`` at
    ``sample_rate_hz`` with the label ``fraction``."""

    def __init__(self, level_mN: float, fraction: float, horizon_samples: int, sample_rate_hz: float, scale_mN: float = 5.0,
                 magnitude_channel: int = 2) -> None:
        super().__init__(level_mN, scale_mN, magnitude_channel)
        h = horizon_samples / sample_rate_hz
        self.fraction = float(fraction)
        self.register_buffer("taus", torch.tensor([fraction * h, (1.0 - fraction) * h]))

    def state(self, z: torch.Tensor) -> torch.Tensor:
        """(B, L) |F| history -> (B, 2) [f at the last sample (mN), f_dot (mN/s)]."""
        raise NotImplementedError

    def score(self, x: torch.Tensor) -> torch.Tensor:
        s = self.state(x[:, :, self.channel].float())
        return (s[:, :1] + s[:, 1:2] * self.taus[None, :]).max(dim=1).values


class LinearExtrapolationNet(_Forecast):
    """Least-squares line through the last ``fit_points`` history samples (``step_s`` apart),
    evaluated at the last sample and extrapolated."""

    def __init__(self, level_mN: float, fraction: float, horizon_samples: int, sample_rate_hz: float, step_s: float,
                 fit_points: int = 5, scale_mN: float = 5.0, magnitude_channel: int = 2) -> None:
        super().__init__(level_mN, fraction, horizon_samples, sample_rate_hz, scale_mN, magnitude_channel)
        if fit_points < 2:
            raise ConfigError(f"fit_points must be >= 2, got {fit_points}")
        tt = torch.arange(-(fit_points - 1), 1, dtype=torch.float32) * step_s  # times of the fitted samples, last = 0
        self.register_buffer("tt", tt - tt.mean())
        self.register_buffer("t_last", -tt.mean())
        self.fit_points = fit_points

    def state(self, z: torch.Tensor) -> torch.Tensor:
        if z.shape[1] < self.fit_points:
            raise ConfigError(f"window of {z.shape[1]} samples is shorter than fit_points={self.fit_points}")
        w = z[:, -self.fit_points:]
        slope = ((w - w.mean(dim=1, keepdim=True)) * self.tt).sum(dim=1) / (self.tt**2).sum()
        return torch.stack([w.mean(dim=1) + slope * self.t_last, slope], dim=1)


class KalmanForecastNet(_Forecast):
    """Constant-velocity Kalman filter over the window's |F| (``step_s`` between samples), then the
    linear forecast of its final state. ``accel_psd``: white-acceleration PSD (mN^2/s^3);
    ``meas_var``: measurement variance (mN^2)."""

    def __init__(self, level_mN: float, fraction: float, horizon_samples: int, sample_rate_hz: float, step_s: float,
                 accel_psd: float = 1.0e4, meas_var: float = 9.0, scale_mN: float = 5.0, magnitude_channel: int = 2) -> None:
        super().__init__(level_mN, fraction, horizon_samples, sample_rate_hz, scale_mN, magnitude_channel)
        dt = step_s
        self.register_buffer("A", torch.tensor([[1.0, dt], [0.0, 1.0]]))
        self.register_buffer("Q", accel_psd * torch.tensor([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]]))
        self.meas_var = meas_var

    def state(self, z: torch.Tensor) -> torch.Tensor:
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


@NETS.register("instant_threshold")
def instant_threshold(threshold_mN: float = 160.0, level_mN: float | None = None, scale_mN: float = 5.0, **_) -> InstantThresholdNet:
    """``level_mN`` (default: the unsafe ``threshold_mN``) is the alarm level."""
    return InstantThresholdNet(threshold_mN if level_mN is None else level_mN, scale_mN)


@NETS.register("linear_extrapolation")
def linear_extrapolation(
    threshold_mN: float, fraction: float, horizon_samples: int, sample_rate_hz: float, step_s: float,
    level_mN: float | None = None, fit_ms: float = 100.0, scale_mN: float = 5.0, **_,
) -> LinearExtrapolationNet:
    """``fit_ms``: the span of the fitted history (``step_s`` apart samples, at least two)."""
    fit_points = max(2, int(round(fit_ms / 1000.0 / step_s)) + 1)
    return LinearExtrapolationNet(threshold_mN if level_mN is None else level_mN, fraction, horizon_samples, sample_rate_hz, step_s,
                                  fit_points, scale_mN)


@NETS.register("kalman_forecast")
def kalman_forecast(
    threshold_mN: float, fraction: float, horizon_samples: int, sample_rate_hz: float, step_s: float,
    accel_psd: float = 1.0e4, meas_var: float = 9.0, level_mN: float | None = None, scale_mN: float = 5.0, **_,
) -> KalmanForecastNet:
    return KalmanForecastNet(threshold_mN if level_mN is None else level_mN, fraction, horizon_samples, sample_rate_hz, step_s,
                             accel_psd, meas_var, scale_mN)
