# @package _global_
# Baseline: threshold, 500 ms ahead, same data and protocol as scleral_lstm_h500.
defaults:
  - override /dataset: scleral
  - override /model: threshold
  - override /protocol: holdout_user

name: scleral_threshold_h500
dataset:
  label:
    horizon_ms: 500
  loader:
    shuffle: true
  window:
    eval_rate_hz: 200   # the alarm of condition C1 reacts at every sensor sample
