# @package _global_
# A ceiling of the 500 ms comparison ("oracle (not deployable)"): the paper's LSTM, trained and tested
# like scleral_lstm_h500, whose input adds the simulator's hidden state to the force history: the lapse
# (time left, drift velocity) and the pivot misalignment (datasets/scleral/simulator.py, channel
# sim_state). Same folds, cut search and metric code; a store without sim_state (real recordings) is
# refused. A learned ceiling: what this network can do knowing what no deployable predictor sees.
defaults:
  - base/scleral
  - override /model: scleral/lstm

name: scleral_oracle_h500
dataset:
  privileged_channels: [sim_state]
