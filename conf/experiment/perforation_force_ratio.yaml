# @package _global_
# The force-ratio rule (f_hat against 0.2 / 0.4 x the training demonstrations' mean f_p) on the same
# folds, features and metric code as Table I: the baseline the classifiers' margins are measured against.
defaults:
  - base/perforation
  - override /model: perforation/force_ratio

name: perforation_force_ratio
