# @package _global_
# Baseline: kalman, 500 ms ahead, same data and protocol as scleral_lstm_h500.
defaults:
  - base/scleral
  - override /model: scleral/kalman

name: scleral_kalman_h500
model:
  lr: 0.0          # not trained
trainer:
  max_epochs: 30   # not trained (the trainer's default)
