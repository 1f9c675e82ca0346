# @package _global_
# What every scleral experiment shares: the holdout over users (train U0, test U1-U5), 500 ms
# ahead, shuffled training windows (the paper keeps them in order: dataset.loader.shuffle=false),
# 40 epochs with early stopping. An experiment includes it first and changes what differs.
defaults:
  - override /dataset: scleral
  - override /protocol: holdout_user

dataset:
  label:
    horizon_ms: 500
  loader:
    shuffle: true
trainer:
  max_epochs: 40
