# @package _global_
# What every palpation experiment shares: the visual-inertial network and the CPU training budget
# (the paper trained 1e4 epochs at lr 1e-4).
defaults:
  - override /dataset: palpation
  - override /model: palpation/visual_inertial

trainer:
  max_epochs: 100        # with early stopping (patience 10): 60 left a fold improving at the budget
callbacks:
  early_stopping_patience: 10
