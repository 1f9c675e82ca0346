# @package _global_
# Table 2 with both encoders (studies pipeline, studies/dvc.yaml; not in make repro: the ImageNet rows take ~7 of
# its 30 minutes on 2 cores): every stage of suture_table1 plus the ImageNet-initialised Lite0 encoder fine-tuned end
# to end (comparison network 2, ImageNet) and the proposed temporal head on its cached features, on the same folds.
defaults:
  - base/suture

name: suture_table2_imagenet
model:
  stages: [encoder, proposed, comparison1, comparison3, mean, ridge_position, lstm_position, encoder_imagenet, proposed_imagenet]
