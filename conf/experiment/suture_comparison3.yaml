# @package _global_
# Comparison network 3 of Tables 1 and 2 (image only, small CNN) on suture_table1's folds, split off so that it trains beside
# the encoder on the second core (make repro's budget: the stages of one fold run one after another on one thread). The
# tables join its fold results to suture_table1's (dataset.report_joined), fold by fold.
defaults:
  - base/suture

name: suture_comparison3
optimize_metric: val/rmse_comparison3.mean   # what a sweeper gets: its validation RMSE
model:
  stages: [comparison3]
