# @package _global_
# Table III: ablation of the best model (Dense-BiLSTM): without Young's modulus, IMU, video.
defaults:
  - base/palpation
  - override /protocol: ablation

name: palpation_table3
