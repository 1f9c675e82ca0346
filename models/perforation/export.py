"""Graphs of the perforation risk classifiers for export (TorchScript / ONNX). The SVM's graph is the
generic compiled decision map (``models.compiled_svm.RBFDecisionGraph``)."""

from __future__ import annotations

import torch
from torch import nn


class RiskClassifierGraph(nn.Module):
    """The neural risk classifier on raw front-end feature histories.

    Input ``features`` (B, L, F) float32 raw, the F feature columns the network reads (by default the
    paper's six [f_hat N, df_hat N/s, v mm/s, a mm/s^2, k_hat, c_hat]; x_c mm when its config names it;
    the manifest's feature_names) (L = the task's history, one row every ``history_stride`` samples,
    oldest first). Outputs ``logits`` (B, n_classes) and ``prob`` (B, n_classes) (softmax); the level
    is the argmax. ``net``: the checkpoint's network (a plain ``nn.Module``), fed features
    standardised by ``mean`` / ``std`` (F,) of the training fold."""

    def __init__(self, net: nn.Module, mean: torch.Tensor, std: torch.Tensor) -> None:
        super().__init__()
        self.net = net
        self.register_buffer("mean", mean.detach().float().clone())
        self.register_buffer("std", std.detach().float().clone())

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        logits = self.net((features - self.mean) / self.std)
        return logits, torch.softmax(logits, dim=-1)
