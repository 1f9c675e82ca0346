# @package _global_
# Optuna search for the palpation visual-inertial network (model palpation/visual_inertial) on the validation R² of
# Fz (optimize_metric val/r2_fz.mean: bigger is better); per-epoch val_loss prunes hopeless trials. One model, not
# a variants table (a variant's overrides would replace the searched keys):
#   python train.py experiment=base/palpation protocol=kfold_balanced hparams_search=palpation
defaults:
  - override /hydra/sweeper: optuna

hydra:
  mode: MULTIRUN
  sweeper:
    optuna_config:
      direction: maximize
      n_trials: 20
      params:
        model.lr: tag(log, interval(3e-4, 1e-2))
        model.hidden: choice(16, 32, 64)
        model.proj: choice(16, 32, 64)
        model.dropout: interval(0.0, 0.4)
        model.weight_decay: tag(log, interval(1e-6, 1e-3))
