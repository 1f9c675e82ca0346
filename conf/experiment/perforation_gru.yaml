# @package _global_
# The neural comparison: a GRU classifier on the same features, labels, folds and class weights.
defaults:
  - base/perforation
  - override /model: perforation/gru

name: perforation_gru
protocol:
  val_fraction: 0.15    # one training demonstration per fold for early stopping
trainer:
  max_epochs: 6
callbacks:
  early_stopping_patience: 2
