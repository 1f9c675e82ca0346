# @package _global_
# Trivial baseline: instantaneous |F| threshold at the predictor rate (40 Hz), its level tuned on the
# fold's validation recordings (best window F1 of the 500 ms label); same data and protocol as scleral_lstm_h500.
defaults:
  - base/scleral
  - override /model: scleral/threshold_tuned

name: scleral_threshold_tuned_h500
dataset:
  label:
    horizon_ms: 500
model:
  lr: 0.0          # not trained
trainer:
  max_epochs: 30   # not trained (the trainer's default)
