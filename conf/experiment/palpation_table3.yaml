# @package _global_
# Table III: ablation of the best model (Dense-BiLSTM): without Young's modulus, IMU, video.
defaults:
  - override /dataset: palpation
  - override /model: palpation/visual_inertial
  - override /protocol: ablation

name: palpation_table3
trainer:
  max_epochs: 60     # CPU budget; the paper trained 1e4 epochs at lr 1e-4
callbacks:
  early_stopping_patience: 10
