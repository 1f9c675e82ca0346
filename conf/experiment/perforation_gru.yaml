# @package _global_
# The neural comparison: a GRU classifier on the same features, labels, folds and class weights.
defaults:
  - base/perforation
  - override /model: perforation/gru

name: perforation_gru
trainer:
  max_epochs: 6
callbacks:
  early_stopping_patience: 2
