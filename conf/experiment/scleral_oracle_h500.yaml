# @package _global_
# A ceiling of the 500 ms comparison ("oracle (not deployable)"): the paper's LSTM, trained and tested
# like scleral_lstm_h500, whose input adds the simulator's hidden lapse state to the force history: time
# left in the lapse and its drift velocity (datasets/scleral/simulator.py, channel sim_state; the issue's
# "hidden lapse state + force history"). Same folds, cut search and metric code; a store without
# sim_state (real recordings) is refused. A learned ceiling: what this network can do, from the same
# training trials, knowing what no deployable predictor sees.
# Chosen on the validation trials (U0, 2026-12-22, val F1 / val beta_react): sim_lapse 0.631 / 0.462;
# all of sim_state (lapse + pivot misalignment) 0.594 / 0.577, its validation loss rising from the first
# epoch (it overfits the training trials' misalignment paths); sim_state with weight_decay 1e-2 0.624 / 0.692.
defaults:
  - base/scleral
  - override /model: scleral/lstm

name: scleral_oracle_h500
dataset:
  privileged_channels: [sim_lapse]
