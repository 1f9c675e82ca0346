# @package _global_
# Table II's backbone comparison (studies pipeline, studies/dvc.yaml; not in make repro, whose 30 minutes on 2 cores it
# would exceed): the backbones without offline ImageNet weights (random, seeded, frozen, at 32 px) beside the
# pre-registered default model and the trivial baselines, on the same folds and metric code as palpation_table2.
defaults:
  - palpation_table2

name: palpation_table2_backbones
optimize_metric: Lite0-BiLSTM/val/r2_fz.mean
protocol:
  variants:
    Dense-BiLSTM: {overrides: [model.backbone=densenet201, model.weights=none, model.input_size=32, model.temporal=bilstm]}
    Res-BiLSTM: {overrides: [model.backbone=resnet18, model.weights=none, model.input_size=32, model.temporal=bilstm]}
    Mobile-BiLSTM: {overrides: [model.backbone=mobilenet_v3_small, model.weights=none, model.input_size=32, model.temporal=bilstm]}
    DenseNet: {overrides: [model.backbone=densenet201, model.weights=none, model.input_size=32, model.temporal=none]}
    Dense-LSTM: {overrides: [model.backbone=densenet201, model.weights=none, model.input_size=32, model.temporal=lstm]}
