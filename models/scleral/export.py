"""Graphs of the scleral online predictor for export (TorchScript / ONNX): the streaming step with its
state made explicit, so a deployment runtime carries it between calls."""

from __future__ import annotations

import torch
from torch import nn


class StreamingStep(nn.Module):
    """One force sample in, the warning probability on the strided history out; the state is the
    window of the last ``span = (history - 1) * stride + 1`` samples, oldest first.

    Inputs: ``window`` (1, span, 3) float32 [Fx, Fy, |F|] mN (zeros at the start of a stream),
    ``force_xy`` (1, 2) float32 mN. Outputs: ``window_next`` (1, span, 3) (the window with the sample
    appended, the oldest dropped) and ``prob`` (1,) = sigmoid(model(window_next[:, ::stride])).

    ``StreamingWarningPredictor`` (``models/scleral/streaming.py``) keeps the same window as a ring
    buffer and emits ``prob`` every ``emit_every`` samples once ``span`` samples have arrived; a caller
    of this graph does the same with the ``prob`` of those steps (the manifest gives the schedule).
    ``net``: the checkpoint's network (a plain ``nn.Module``, not the LightningModule), fed the
    window standardised by ``mean`` / ``std`` (3,) (the training statistics; 0 / 1 for a net on raw input)."""

    def __init__(self, net: nn.Module, mean: torch.Tensor, std: torch.Tensor, history: int, stride: int) -> None:
        super().__init__()
        self.net, self.history, self.stride = net, int(history), int(stride)
        self.register_buffer("mean", mean.detach().float().clone())
        self.register_buffer("std", std.detach().float().clone())
        self.span = (self.history - 1) * self.stride + 1

    def forward(self, window: torch.Tensor, force_xy: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        magnitude = torch.sqrt((force_xy * force_xy).sum(-1, keepdim=True))
        sample = torch.cat([force_xy, magnitude], dim=-1).unsqueeze(1)
        window_next = torch.cat([window[:, 1:], sample], dim=1)
        x = (window_next[:, :: self.stride] - self.mean) / self.std
        prob = torch.sigmoid(self.net(x)).reshape(-1)
        return window_next, prob
