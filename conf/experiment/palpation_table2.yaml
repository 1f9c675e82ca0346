# @package _global_
# Table II: architectures (backbone x temporal model), 5-fold balanced CV. The CPU default runs a
# documented subset of light backbones at 32 x 32; `size=paper` with the paper's nine (see README).
defaults:
  - base/palpation
  - override /protocol: variants

name: palpation_table2
protocol:
  variants:
    Dense-BiLSTM: {overrides: [model.backbone=densenet201, model.temporal=bilstm]}
    Res-BiLSTM: {overrides: [model.backbone=resnet18, model.temporal=bilstm]}
    Mobile-BiLSTM: {overrides: [model.backbone=mobilenet_v3_small, model.temporal=bilstm]}
    DenseNet: {overrides: [model.backbone=densenet201, model.temporal=none]}
    Dense-LSTM: {overrides: [model.backbone=densenet201, model.temporal=lstm]}
