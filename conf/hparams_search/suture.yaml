# @package _global_
# Optuna search for the suture networks (model suture/proposed) on the proposed network's validation RMSE (N)
# (optimize_metric val/rmse_proposed.mean: smaller is better); per-epoch val_loss of every stage prunes.
#   python train.py experiment=suture_table1 hparams_search=suture
defaults:
  - override /hydra/sweeper: optuna

hydra:
  mode: MULTIRUN
  sweeper:
    optuna_config:
      direction: minimize
      n_trials: 20
      params:
        model.encoder.lr: tag(log, interval(1e-4, 3e-3))
        model.proposed.lr: tag(log, interval(1e-4, 3e-3))
        model.proposed.dropout: interval(0.0, 0.5)
        model.proposed.window: choice(16, 32)
