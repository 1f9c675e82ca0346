# @package _global_
# The networks behind Table 1 and the case III study: multi-data (all cases mixed), trained on phantom instances 1-3 and
# tested offline on instance 0 (holdout: a held-out vessel model, as the paper tests), the fold the navigation study
# (evaluate.py dataset=endovascular mode=navigation) drives on those test phantoms and DAgger starts from. The paper's
# multi-data mixes cases I and II; here case III joins it, so the same network pair also runs case III (the eye-hand
# study). Two studies (studies/dvc.yaml): the full leave-one-phantom-out of the offline table (experiment=
# endovascular_logo, mean +- SD over one fold per phantom instance) and Table 1's "case data" rows (each case group's own
# demonstrations, experiment=endovascular_case_data).
defaults:
  - base/endovascular
  - override /protocol: variants

name: endovascular_table1
optimize_metric: multi/val/action.accuracy.mean   # what a sweeper gets: the multi-data action network's validation accuracy
protocol:
  base: {name: holdout, group_col: phantom_index, train_groups: [1, 2, 3], val_fraction: 0.15, val_stratify_col: abnormal_fraction}
  variants:
    multi: {overrides: ["datamodule.train_cases=null"]}
