# Root config of train.py: one group per concern; an experiment file overrides groups and values.
defaults:
  - paths: default
  - dataset: scleral
  - model: scleral/lstm
  - optional datamodule: ${dataset}
  - protocol: holdout_user
  - trainer: cpu
  - callbacks: default
  - logger: mlflow
  - tracking: sqlite
  - _self_
  - experiment: null
  - hparams_search: null   # an Optuna study over a family's search space (conf/hparams_search/<family>.yaml)

# Data scale of the simulator: smoke | default | paper.
size: default
seed: 0
# torch's intra-op threads: 1 gives the same numbers on every machine (pipelines.trainer.set_torch_threads);
# null = one per core
torch_threads: 1
# Name of the experiment: the mlflow parent run, the checkpoint and report folders.
name: ${dataset.run_name}
# The value train.py returns to a sweeper (e.g. Optuna), per dataset.
optimize_metric: ${dataset.optimize_metric}
# Resume an unfinished parent run with the same config (skips completed folds).
resume: true
paths:
  run_dir: ${dataset.family}/${paths.run_key}   # checkpoints/<family>/<run key>, reports/<family>/<run key>, ...

evaluation:
  n_plots: 3

hydra:
  job:
    chdir: false
    config:
      override_dirname:   # the sweep job's part of paths.run_key: what does not change the computation is left out
        # (an Optuna trial's storage, study and study run too: its number, optuna.trial, stays and keys its files)
        exclude_keys: [paths.root, tracking.uri, tracking.artifact_location, trainer.enable_progress_bar, resume, progress,
                       optuna.storage, optuna.study, optuna.study_run]
  run:
    dir: outputs/${name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}-${name}   # the name too: two multiruns started in the same second write apart
