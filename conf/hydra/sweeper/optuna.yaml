# The Optuna sweeper (hydra_plugins/surgforce_optuna_sweeper): one train.py job per trial, through the chosen
# launcher, a study in an SQLite file under paths.root that a rerun resumes, an mlflow study run with every trial's
# parent run nested under it and the best parameters. A family's search space: conf/hparams_search/<family>.yaml.
#   python train.py experiment=<recipe> hparams_search=<family>
#   python train.py -m hydra/sweeper=optuna experiment=<recipe> 'model.lr=tag(log,interval(1e-4,1e-2))' hydra.sweeper.optuna_config.n_trials=4
_target_: hydra_plugins.surgforce_optuna_sweeper.optuna_sweeper.OptunaSweeper
_recursive_: false          # sampler / pruner are built by the sweeper (the pruner in each trial's job)
optuna_config:
  storage: sqlite:///${paths.root}/optuna/${.study_name}.db
  study_name: ${name}       # rerunning with the same name resumes the study (a different search under it is refused)
  direction: maximize       # of optimize_metric (the validation objective train.py returns): set by hparams_search/<family>
  n_trials: 20              # finished (completed + pruned) trials wanted in the study, earlier runs' included
  n_jobs: null              # trials launched at once (set it for Ray / Slurm); null: hydra.launcher.n_jobs (joblib), else 1
  sampler:
    _target_: optuna.samplers.TPESampler
    seed: ${seed}
  # Prunes a trial from its per-epoch validation metric (callbacks.monitor, e.g. val_loss, sign set by the study's
  # direction) at step fit * trainer.max_epochs + epoch (pipelines/trial.py); null: never prune.
  pruner:
    _target_: optuna.pruners.MedianPruner
    n_startup_trials: 3     # trials that run to the end before any is pruned
    n_warmup_steps: 2       # steps never pruned: the first fit's first epochs
  params: {}                # key: interval(a, b) | tag(log, interval(a, b)) | choice(x, y) | range(a, b)
