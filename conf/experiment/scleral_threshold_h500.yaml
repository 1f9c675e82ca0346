# @package _global_
# Baseline: the instantaneous threshold (condition C1), same data and protocol as scleral_lstm_h500.
defaults:
  - base/scleral
  - override /model: scleral/threshold

name: scleral_threshold_h500
dataset:
  window:
    eval_rate_hz: 200   # the alarm of condition C1 reacts at every sensor sample
model:
  lr: 0.0          # not trained
trainer:
  max_epochs: 30   # not trained (the trainer's default)
