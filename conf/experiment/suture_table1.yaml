# @package _global_
# Tables 1 and 2 of the suture paper: train on views 75 / 60 / 45 deg, test on the 10 others; one
# fold fits stage 1 (encoder = comparison network 2), stage 2 (the proposed network), comparison
# networks 1 and 3 and the trivial baselines, so both tables come from the same runs.
defaults:
  - base/suture

name: suture_table1
