# @package _global_
# Baseline: rnn, 500 ms ahead, same data and protocol as scleral_lstm_h500.
defaults:
  - override /dataset: scleral
  - override /model: rnn
  - override /protocol: holdout_user

name: scleral_rnn_h500
dataset:
  label:
    horizon_ms: 500
  loader:
    shuffle: true
model:
  lr: 1.0e-3   # as the LSTM experiment (CPU budget); the paper gives no RNN settings
trainer:
  max_epochs: 40
