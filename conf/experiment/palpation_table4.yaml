# @package _global_
# Table IV: Fz on unseen tissue (leave one tissue out) and three-axis forces (5-fold), against the
# Fz baseline (5-fold, all inputs) of the same model; the trivial baselines on the unseen-tissue folds.
defaults:
  - base/palpation
  - override /protocol: variants_kfold_balanced

name: palpation_table4
optimize_metric: fz_baseline/val/r2_fz.mean   # what a sweeper gets: the pre-registered model's validation R²
tables:
  reference: fz_baseline
  reference_rule: preregistered
protocol:
  variants:
    fz_baseline: {overrides: []}
    fz_unseen_tissue:
      overrides: []
      protocol: {name: leave_one_group_out, group_col: tissue, val_fraction: 0.1}
    combined: {overrides: ["model.outputs=[fx,fy,fz]"]}
    mean_unseen_tissue:
      overrides: [model.estimator.kind=mean, model.inputs.video=false, model.inputs.imu=false, model.inputs.modulus=false]
      protocol: {name: leave_one_group_out, group_col: tissue, val_fraction: 0.1}
    ridge_imu_unseen_tissue:
      overrides: [model.estimator.kind=ridge_imu, model.inputs.video=false]
      protocol: {name: leave_one_group_out, group_col: tissue, val_fraction: 0.1}
