# @package _global_
# Tables 1 and 2 with the paper's settings (a GPU run): 288 + 120 sequences at 240 x 320 and 60 Hz, the
# encoder at full width with the original 'valid' padding, Adam 1e-4 for both stages, no dropout, every
# training frame / window in each epoch. `python train.py experiment=suture_table1_paper trainer=gpu`
# (size=paper is set here). What stays ours: the stage-2 position inputs (position + displacement since
# the grasp, block-balanced against the features; conf/model/suture/proposed.yaml) and early stopping on
# the validation sequences.
defaults:
  - base/suture

name: suture_table1_paper
size: paper
model:
  encoder: {width: 1.0, stem_scale: 0.5, padding: valid, lr: 1.0e-4, frames_per_epoch: 0}
  proposed: {dropout: 0.0, lr: 1.0e-4, windows_per_epoch: 0}
  comparison1: {dropout: 0.0, lr: 1.0e-4, windows_per_epoch: 0}
  comparison3: {lr: 1.0e-4}
  lstm_position: {lr: 1.0e-4, windows_per_epoch: 0}
trainer:
  max_epochs: 50
callbacks:
  early_stopping_patience: 5
