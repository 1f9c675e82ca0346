# @package _global_
# Tables 1 and 2 of the suture paper: train on views 75 / 60 / 45 deg, test on the 10 others; one
# fold fits stage 1 (encoder = comparison network 2), stage 2 (the proposed network), comparison
# network 1 and the trivial baselines; comparison network 3 (independent of the encoder) is
# experiment suture_comparison3 on the same folds, trained beside it and joined in the tables.
defaults:
  - base/suture

name: suture_table1
model:
  stages: [encoder, proposed, comparison1, mean, ridge_position, lstm_position]
