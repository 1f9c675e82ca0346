# @package _global_
# The paper's LSTM, 250 ms ahead, trained on user U0, tested on U1-U5 (Tables II-III, C2 predictor).
defaults:
  - base/scleral
  - override /model: scleral/lstm

name: scleral_lstm_h250
dataset:
  label:
    horizon_ms: 250
