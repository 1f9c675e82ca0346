# @package _global_
# The offline accuracy table over every held-out vessel model (a study, studies/dvc.yaml): the multi-data networks of
# Table 1 trained once per phantom instance left out (leave one phantom out, mean +- SD over the folds), beside the
# majority action and the force threshold on the same folds. Fold out_0 is the main chain's holdout (endovascular_table1).
defaults:
  - base/endovascular
  - override /protocol: variants

name: endovascular_logo
optimize_metric: multi/val/action.accuracy.mean
protocol:
  base: {name: leave_one_group_out, group_col: phantom_index, val_fraction: 0.15, val_stratify_col: abnormal_fraction}
  variants:
    multi: {overrides: ["datamodule.train_cases=null"]}
