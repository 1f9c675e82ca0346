# @package _global_
# Trivial baseline of the k-fold group: the tuned instantaneous |F| threshold (level chosen on each fold's
# validation recordings) over the same 5 folds as scleral_kfold_lstm_h500, so that row gets a paired margin.
defaults:
  - base/scleral
  - override /model: scleral/threshold_tuned
  - override /protocol: kfold_trial

name: scleral_kfold_threshold_tuned_h500
dataset:
  label:
    horizon_ms: 500
model:
  lr: 0.0          # not trained
trainer:
  max_epochs: 30   # not trained (the trainer's default)
