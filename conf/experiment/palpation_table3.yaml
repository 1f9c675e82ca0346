# @package _global_
# Table III: ablation of the pre-registered model (Dense-BiLSTM): without Young's modulus, IMU, video,
# and video alone; the trivial baselines as rows of the same folds. On a store that lacks an input
# (e.g. no IMU), the variants needing it are skipped and named in the footnotes.
defaults:
  - base/palpation
  - override /protocol: ablation

name: palpation_table3
optimize_metric: all/val/r2_fz.mean   # what a sweeper gets: the pre-registered model's validation R²
tables:
  reference: all               # the full model: each ablation is marked against it
  reference_rule: preregistered
protocol:
  variants:                    # added to the ablation's variants: video alone, the trivial baselines on the same folds
    video_only: {overrides: [model.inputs.imu=false, model.inputs.modulus=false, model.inputs.kinematics=false]}
    Mean: {overrides: [model.estimator.kind=mean, model.inputs.video=false, model.inputs.imu=false, model.inputs.modulus=false]}
    Ridge-IMU: {overrides: [model.estimator.kind=ridge_imu, model.inputs.video=false]}
    Ridge-Grey8: {overrides: [model.estimator.kind=ridge_grey, model.inputs.video=false, model.inputs.imu=false, model.inputs.modulus=false, model.inputs.grey=8]}
