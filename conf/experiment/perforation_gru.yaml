# @package _global_
# The neural comparison: a GRU classifier on the same features, labels, folds and class weights.
defaults:
  - base/perforation
  - override /model: perforation/gru

name: perforation_gru
trainer:
  max_epochs: 40            # ~35 optimiser steps an epoch; 6 epochs left 3 of 4 folds improving (convergence record)
callbacks:
  early_stopping_patience: 5
