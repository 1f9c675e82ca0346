# @package _global_
# Baseline: the instantaneous threshold (condition C1), same data and protocol as scleral_lstm_h500.
defaults:
  - base/scleral
  - override /model: scleral/threshold

name: scleral_threshold_h500
dataset:
  window:
    eval_rate_hz: 200   # the alarm of condition C1 reacts at every sensor sample
