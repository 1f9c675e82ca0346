# @package _global_
# Table 1's "case data" against "multi-data" (a study, studies/dvc.yaml): one network pair per case group trained on that
# group's own demonstrations, beside the multi-data pair trained the same way, each on the fold that holds out phantom
# instance 0 (holdout: trained on instances 1-3, tested on instance 0, the navigation study's test phantoms). The study's
# closed loop (evaluate.py mode=navigation navigation.experiment=endovascular_case_data, see studies/dvc.yaml) runs
# cnn_case, cnn_multi and the force-threshold variant on these networks. A case III data variant is one more entry
# (case_III, train_cases [III]) and navigation.training_data.case.III.
defaults:
  - base/endovascular
  - override /protocol: variants

name: endovascular_case_data
optimize_metric: multi/val/action.accuracy.mean
protocol:
  base: {name: holdout, group_col: phantom_index, train_groups: [1, 2, 3], val_fraction: 0.15, val_stratify_col: abnormal_fraction}
  variants:
    case_I: {overrides: ["datamodule.train_cases=[I]"]}
    case_II: {overrides: ["datamodule.train_cases=[II]"]}
    multi: {overrides: ["datamodule.train_cases=null"]}
