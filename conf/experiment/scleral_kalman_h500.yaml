# @package _global_
# Baseline: kalman, 500 ms ahead, same data and protocol as scleral_lstm_h500.
defaults:
  - base/scleral
  - override /model: scleral/kalman

name: scleral_kalman_h500
