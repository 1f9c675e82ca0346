# @package _global_
# Table II at the paper's scale, for a GPU: the nine backbones of the paper with BiLSTM, plus
# DenseNet without a temporal model and with an LSTM; each backbone at its own input size.
#   python train.py experiment=palpation_table2_paper size=paper trainer=gpu model.weights=imagenet
defaults:
  - base/palpation
  - override /protocol: variants_kfold_balanced

name: palpation_table2_paper
model:
  lr: 1.0e-4
protocol:
  variants:
    VGG-BiLSTM: {overrides: [model.backbone=vgg16, model.input_size=224]}
    Res-BiLSTM: {overrides: [model.backbone=resnet50, model.input_size=224]}
    Inception-BiLSTM: {overrides: [model.backbone=inception_v3, model.input_size=299]}
    InceptionRes-BiLSTM: {overrides: [model.backbone=inception_resnet_v2, model.input_size=299]}
    NAS-BiLSTM: {overrides: [model.backbone=nasnet, model.input_size=331]}
    ViT-BiLSTM: {overrides: [model.backbone=vit_l_16, model.input_size=224]}
    Mobile-BiLSTM: {overrides: [model.backbone=mobilenet_v3_small, model.input_size=224]}
    Efficient-BiLSTM: {overrides: [model.backbone=efficientnet_b0, model.input_size=224]}
    Dense-BiLSTM: {overrides: [model.backbone=densenet201, model.input_size=224]}
    DenseNet: {overrides: [model.backbone=densenet201, model.input_size=224, model.temporal=none]}
    Dense-LSTM: {overrides: [model.backbone=densenet201, model.input_size=224, model.temporal=lstm]}
trainer:
  max_epochs: 2000
callbacks:
  early_stopping_patience: 100
