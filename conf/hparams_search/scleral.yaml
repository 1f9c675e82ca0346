# @package _global_
# Optuna search for the scleral warning networks (model scleral/lstm or scleral/rnn), on the validation F1
# (optimize_metric val/f1.mean: bigger is better); per-epoch val_loss prunes hopeless trials.
#   python train.py experiment=scleral_lstm_h500 hparams_search=scleral
#   python train.py experiment=scleral_lstm_h500 hparams_search=scleral size=smoke trainer.max_epochs=2 hydra.sweeper.optuna_config.n_trials=4
defaults:
  - override /hydra/sweeper: optuna

hydra:
  mode: MULTIRUN
  sweeper:
    optuna_config:
      direction: maximize
      n_trials: 20
      params:
        model.lr: tag(log, interval(1e-4, 1e-2))
        model.net_kwargs.hidden_size: choice(32, 64, 100, 128)
        model.weight_decay: choice(0.0, 1e-5, 1e-4)
        model.pos_weight: choice(1.0, 3.0, 10.0)       # BCE weight of the dangerous windows (~7 % of them)
        dataset.loader.batch_size: choice(128, 250, 500)
