# @package _global_
# Trivial baseline: least-squares extrapolation of |F| over the 500 ms horizon, its level tuned on the
# fold's validation recordings (best window F1); same data and protocol as scleral_lstm_h500.
defaults:
  - base/scleral
  - override /model: scleral/extrapolation

name: scleral_extrapolation_h500
dataset:
  label:
    horizon_ms: 500
model:
  lr: 0.0          # not trained
trainer:
  max_epochs: 30   # not trained (the trainer's default)
