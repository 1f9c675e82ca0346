"""Streaming early-warning predictor: one 200 Hz force sample in, the current status out.

It keeps a ring buffer of the last ``span`` samples (the state carried between steps) and runs the
model on the strided history every ``emit_every`` samples (40 Hz as in the paper: every 5th
sample); between emissions the last status is held. On the same stream it gives exactly the
probabilities the batch model gives on the evaluation windows.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from models.scleral.warning_module import WarningModule


class StreamingWarningPredictor:
    """``update(force_xy) -> bool`` warning; ``last_prob`` is the latest emitted probability."""

    def __init__(self, module: WarningModule, history: int, stride: int, emit_every: int, threshold: float | None = None) -> None:
        """``threshold``: the probability cut of the warning; None: the module's tuned ``decision_cut``."""
        self.module = module.eval()
        threshold = float(getattr(module, "decision_cut", 0.5)) if threshold is None else float(threshold)
        self.history, self.stride, self.emit_every, self.threshold = history, stride, emit_every, threshold
        self.span = (history - 1) * stride + 1
        self.buffer = np.zeros((self.span, 3), dtype=np.float32)
        self.k = 0
        self.warning = False
        self.last_prob = float("nan")
        self._x = torch.zeros((1, history, 3))

    def reset(self) -> None:
        self.buffer[:] = 0
        self.k = 0
        self.warning = False
        self.last_prob = float("nan")

    def update(self, force_xy) -> bool:
        fx, fy = float(force_xy[0]), float(force_xy[1])
        self.buffer[self.k % self.span] = (fx, fy, math.hypot(fx, fy))
        k = self.k
        self.k += 1
        if k >= self.span - 1 and (k - (self.span - 1)) % self.emit_every == 0:
            idx = (np.arange(k - self.span + 1, k + 1, self.stride)) % self.span
            self._x[0] = torch.from_numpy(self.buffer[idx])
            with torch.inference_mode():
                self.last_prob = float(torch.sigmoid(self.module(self._x))[0])
            self.warning = self.last_prob > self.threshold
        return self.warning
