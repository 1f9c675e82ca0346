# @package _global_
# Optuna search for the perforation risk GRU (model perforation/gru) on the validation balanced accuracy
# (optimize_metric val/balanced_accuracy.mean: bigger is better); per-epoch val_loss prunes hopeless trials.
# The paper's SVM: hparams_search=perforation_svm.
#   python train.py experiment=perforation_gru hparams_search=perforation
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
        model.net_kwargs.hidden_size: choice(16, 32, 64)
        model.weight_decay: choice(0.0, 1e-5, 1e-4)
        model.window.history_s: choice(0.05, 0.1, 0.2)   # s of history (10, 20, 40 steps of model.window.stride_s = 5 ms)
