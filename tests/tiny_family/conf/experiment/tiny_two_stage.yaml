# @package _global_
defaults:
  - override /dataset: tiny
  - override /model: tiny/two_stage
  - override /protocol: kfold_trial

name: tiny_two_stage
protocol:
  n_splits: 3
  stratify_col: subject
trainer:
  max_epochs: 3
callbacks:
  early_stopping_patience: 0
