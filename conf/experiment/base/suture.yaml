# @package _global_
# What every suture experiment shares: the paper's networks and baselines, unseen camera views,
# the CPU training budget (epochs of model.*.frames_per_epoch / windows_per_epoch samples).
defaults:
  - override /dataset: suture
  - override /model: suture/proposed
  - override /protocol: unseen_view

trainer:
  max_epochs: 24          # every stage; the encoder's epoch is 150 steps (model.encoder.frames_per_epoch / batch 10): 6 epochs ended improving
callbacks:
  early_stopping_patience: 4
