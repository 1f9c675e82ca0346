"""A recurrent network over feature histories: one recurrent layer (LSTM, RNN or GRU), tanh, fully
connected layers, one logit or class logits. Families register their configurations in ``NETS``."""

from __future__ import annotations

import torch
from torch import nn

from core.errors import UnknownNameError


class RecurrentNet(nn.Module):
    """One recurrent layer -> tanh -> fully connected layers -> one logit (or ``n_outputs`` class logits).

    Input (B, L, C) normalised features; output (B,) logits (a sigmoid, if any, lives in the loss and
    in ``predict``) or (B, n_outputs).
    """

    uses_raw_input = False
    trainable = True

    def __init__(self, input_size: int, cell: str = "lstm", hidden_size: int = 100, fc_sizes: tuple[int, ...] = (100, 100), n_outputs: int = 1) -> None:
        super().__init__()
        cells = {"lstm": nn.LSTM, "rnn": nn.RNN, "gru": nn.GRU}
        if cell not in cells:
            raise UnknownNameError(f"unknown cell '{cell}'; valid: {sorted(cells)}")
        self.rnn = cells[cell](input_size, hidden_size, batch_first=True)
        layers: list[nn.Module] = []
        width = hidden_size
        for size in fc_sizes:
            layers += [nn.Linear(width, size), nn.Tanh()]
            width = size
        layers.append(nn.Linear(width, n_outputs))
        self.head = nn.Sequential(*layers)
        self.n_outputs = n_outputs

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, L, C) -> (B,) logits, or (B, n_outputs) class logits when n_outputs > 1."""
        out, _ = self.rnn(x)
        logits = self.head(torch.tanh(out[:, -1]))
        return logits.squeeze(-1) if self.n_outputs == 1 else logits
