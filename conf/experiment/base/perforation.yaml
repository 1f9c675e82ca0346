# @package _global_
# What every perforation experiment shares: the paper's 4-fold cross-validation over demonstrations.
defaults:
  - override /dataset: perforation
  - override /protocol: kfold_demonstration
