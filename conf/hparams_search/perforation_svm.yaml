# @package _global_
# Optuna search for the paper's C-SVM (model perforation/svm_rbf) on the validation balanced accuracy (bigger is
# better). An estimator has no epochs: nothing to prune (pruner null). model.grid, the per-fold validation grid,
# stays null: the study is the search.
#   python train.py experiment=perforation_table1 hparams_search=perforation_svm
defaults:
  - override /hydra/sweeper: optuna

hydra:
  mode: MULTIRUN
  sweeper:
    optuna_config:
      direction: maximize
      n_trials: 20
      pruner: null
      params:
        model.C: tag(log, interval(0.1, 1000.0))
        model.gamma: choice(scale, 0.03, 0.1, 0.3, 1.0)
