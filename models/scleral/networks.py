"""The scleral paper's LSTM (one LSTM layer of 100, tanh, two FC of 100, a sigmoid output with BCE) and
the plain-RNN baseline with the same head, registered in ``NETS``."""

from __future__ import annotations

from models.recurrent import RecurrentNet
from models.registry import NETS


@NETS.register("lstm")
def lstm(input_size: int, hidden_size: int = 100, fc_sizes=(100, 100), **_) -> RecurrentNet:
    return RecurrentNet(input_size, "lstm", hidden_size, tuple(fc_sizes))


@NETS.register("rnn")
def rnn(input_size: int, hidden_size: int = 100, fc_sizes=(100, 100), **_) -> RecurrentNet:
    return RecurrentNet(input_size, "rnn", hidden_size, tuple(fc_sizes))
