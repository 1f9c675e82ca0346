# @package _global_
# Plain RNN baseline, 500 ms ahead, same data and protocol as scleral_lstm_h500.
defaults:
  - base/scleral
  - override /model: scleral/rnn

name: scleral_rnn_h500  # the paper gives no RNN settings: those of the LSTM
