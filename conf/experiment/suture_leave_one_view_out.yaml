# @package _global_
# Every view tested once with all other views in training (13 folds at the default size: about an
# hour on 2 CPU cores; size=smoke for a check). Table 2's margins pair the folds (one view each).
defaults:
  - base/suture
  - override /protocol: leave_one_view_out

name: suture_leave_one_view_out
