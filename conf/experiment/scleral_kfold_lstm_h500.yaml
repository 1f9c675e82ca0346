# @package _global_
# The LSTM 500 ms ahead under 5-fold cross-validation over trials (all users), stratified by user.
defaults:
  - base/scleral
  - override /model: scleral/lstm
  - override /protocol: kfold_trial

name: scleral_kfold_lstm_h500
trainer:
  max_epochs: 12   # 5 folds x 12 epochs keeps `make repro` under 10 minutes on 2 cores
