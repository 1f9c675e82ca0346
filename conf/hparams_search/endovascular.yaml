# @package _global_
# Optuna search for the endovascular action network (model endovascular/cnn, stage action) on its validation
# balanced accuracy (optimize_metric val/action.balanced_accuracy.mean: bigger is better); per-epoch val_loss of
# each stage prunes. One training run, not the variants of endovascular_table1:
#   python train.py experiment=base/endovascular hparams_search=endovascular
defaults:
  - override /hydra/sweeper: optuna

hydra:
  mode: MULTIRUN
  sweeper:
    optuna_config:
      direction: maximize
      n_trials: 20
      params:
        model.action.lr: tag(log, interval(1e-3, 2e-2))
        model.action.hidden: choice(32, 64, 128)
        model.action.dropout: interval(0.0, 0.5)
        model.action.lr_decay: interval(0.85, 0.99)
        model.action.class_weight: choice(none, sqrt, balanced)
