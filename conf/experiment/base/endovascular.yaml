# @package _global_
# What every endovascular experiment shares: the paper's two networks (+ the threshold baseline), leave one phantom out,
# the CPU training budget (epochs of datamodule.samples_per_epoch images / force_windows_per_epoch windows).
defaults:
  - override /dataset: endovascular
  - override /model: endovascular/cnn
  - override /protocol: leave_one_phantom_out

trainer:
  max_epochs: 30         # x 1024 images (32 batches) per epoch: about 1.5 s an epoch on one core; the whole chain's budget is 6 min
callbacks:
  early_stopping_patience: 4
