# @package _global_
# What every scleral experiment shares: the holdout over users (train U0, test U1-U5), 500 ms
# ahead, shuffled training windows (the paper keeps them in order: dataset.loader.shuffle=false),
# Adam 1e-3, 40 epochs with early stopping. An experiment includes it first and changes what differs.
defaults:
  - override /dataset: scleral
  - override /protocol: holdout_user

dataset:
  label:
    horizon_ms: 500
  loader:
    shuffle: true
model:
  # The paper's Adam 2e-5 needed 90 GPU-minutes; on 2 CPU cores we use 1e-3 and shuffled windows
  # (model.lr=2e-5 dataset.loader.shuffle=false restores the paper's setting).
  lr: 1.0e-3
trainer:
  max_epochs: 40
protocol:
  # validation trials of both kinds, those that cross the unsafe level and those that do not (at
  # least one of each at every size: the smoke split of 6 trials had none that crossed it, so its
  # F1 and the tuned cut were undefined); peak_force_mN is a manifest column of the store
  val_stratify_col: peak_force_mN>${dataset.label.threshold_mN}
