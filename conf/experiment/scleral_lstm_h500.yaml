# @package _global_
# The paper's LSTM, 500 ms ahead, trained on user U0, tested on U1-U5 (Tables II-III, C3 predictor).
defaults:
  - base/scleral
  - override /model: scleral/lstm

name: scleral_lstm_h500
model:
  # The paper's Adam 2e-5 needed 90 GPU-minutes; on 2 CPU cores we use 1e-3 and shuffled windows
  # (model.lr=2e-5 dataset.loader.shuffle=false restores the paper's setting).
  lr: 1.0e-3
