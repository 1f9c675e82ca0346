"""The scleral paper's LSTM and the plain-RNN baseline, registered in ``NETS``."""

from __future__ import annotations

from models.recurrent import RecurrentNet
from models.registry import NETS


@NETS.register("lstm")
def lstm(input_size: int, hidden_size: int = 100, fc_sizes=(100, 100), **_) -> RecurrentNet:
    return RecurrentNet(input_size, "lstm", hidden_size, tuple(fc_sizes))


@NETS.register("rnn")
def rnn(input_size: int, hidden_size: int = 100, fc_sizes=(100, 100), **_) -> RecurrentNet:
    return RecurrentNet(input_size, "rnn", hidden_size, tuple(fc_sizes))
