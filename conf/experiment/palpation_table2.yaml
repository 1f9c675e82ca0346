# @package _global_
# Table II: architectures (backbone x temporal model), 5-fold balanced CV, with the trivial
# baselines run by the same folds and metrics: the default model (Lite0-BiLSTM, ImageNet) here; the random-init
# backbones at 32 x 32 in palpation_table2_backbones (studies pipeline); `size=paper` with the paper's nine (see docs/families/palpation.md).
defaults:
  - base/palpation
  - override /protocol: variants_kfold_balanced

name: palpation_table2
optimize_metric: Lite0-BiLSTM/val/r2_fz.mean   # what a sweeper gets: the pre-registered model's validation R²
tables:
  reference: Lite0-BiLSTM      # pre-registered reference of the significance marks (not chosen on test): the family's default model
  reference_rule: preregistered  # or best_on_test: the paper's choice (highest mean test R² of Fz), labelled so
protocol:
  variants:
    # ImageNet weights offline (the default model). The backbones without offline weights (random, seeded, frozen, at 32 px:
    # Dense-BiLSTM, Res-BiLSTM, Mobile-BiLSTM, DenseNet, Dense-LSTM) are experiment palpation_table2_backbones, in the
    # studies pipeline (studies/dvc.yaml): about 7 of make repro's 30 minutes on 2 cores
    Lite0-BiLSTM: {overrides: [model.backbone=efficientnet_lite0, model.weights=imagenet, model.temporal=bilstm]}
    # trivial baselines (models/palpation/baselines.py): same folds, same metric code
    Mean: {overrides: [model.estimator.kind=mean, model.inputs.video=false, model.inputs.imu=false, model.inputs.modulus=false]}
    Ridge-IMU: {overrides: [model.estimator.kind=ridge_imu, model.inputs.video=false]}
    Ridge-Grey8: {overrides: [model.estimator.kind=ridge_grey, model.inputs.video=false, model.inputs.imu=false, model.inputs.modulus=false, model.inputs.grey=8]}
