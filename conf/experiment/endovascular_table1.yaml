# @package _global_
# The networks behind Table 1 and the case III study, one training run per training data: case I data, case II data
# (each case group's own demonstrations) and multi-data (all cases mixed), so the navigation study (evaluate.py
# dataset=endovascular mode=navigation) compares "case data" with "multi-data" as Table 1 does. The paper's multi-data
# mixes cases I and II; here case III joins it, so the same network pair also runs case III (the eye-hand study).
# A case III data variant is one more entry (case_III, train_cases [III]) and navigation.training_data.case.III.
# Protocols (CPU budget): multi-data runs the full leave-one-phantom-out (one fold per phantom instance: the offline
# accuracy table, mean +- SD over folds); each case-data variant runs its fold that holds out instance 0 only (holdout:
# trained on instances 1-3, tested on instance 0: the phantoms of the navigation study, the same as multi's fold out_0).
defaults:
  - base/endovascular
  - override /protocol: variants

name: endovascular_table1
optimize_metric: multi/val/action.accuracy.mean   # what a sweeper gets: the multi-data action network's validation accuracy
protocol:
  base: {name: leave_one_group_out, group_col: phantom_index, val_fraction: 0.15, val_stratify_col: abnormal_fraction}
  variants:
    case_I:
      overrides: ["datamodule.train_cases=[I]"]
      protocol: {name: holdout, group_col: phantom_index, train_groups: [1, 2, 3], val_fraction: 0.15, val_stratify_col: abnormal_fraction}
    case_II:
      overrides: ["datamodule.train_cases=[II]"]
      protocol: {name: holdout, group_col: phantom_index, train_groups: [1, 2, 3], val_fraction: 0.15, val_stratify_col: abnormal_fraction}
    multi: {overrides: ["datamodule.train_cases=null"]}
