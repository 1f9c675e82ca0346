# @package _global_
# The LSTM 500 ms ahead under 5-fold cross-validation over trials (all users), stratified by user.
defaults:
  - base/scleral
  - override /model: scleral/lstm
  - override /protocol: kfold_trial

name: scleral_kfold_lstm_h500
trainer:
  max_epochs: 30   # with early stopping (patience 8); 12 left 4 of 5 folds improving at the budget (convergence record)
