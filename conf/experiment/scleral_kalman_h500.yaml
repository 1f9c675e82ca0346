# @package _global_
# Baseline: kalman, 500 ms ahead, same data and protocol as scleral_lstm_h500.
defaults:
  - override /dataset: scleral
  - override /model: kalman
  - override /protocol: holdout_user

name: scleral_kalman_h500
dataset:
  label:
    horizon_ms: 500
  loader:
    shuffle: true
