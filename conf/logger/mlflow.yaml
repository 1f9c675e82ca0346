# The Lightning logger of every fit: a fold's (and a stage's) training curves go into its mlflow run.
# The fit gives run_id (and prefix, a stage's name in a fold of several stages) at instantiation.
_target_: lightning.pytorch.loggers.MLFlowLogger
experiment_name: ${tracking.experiment}
tracking_uri: ${tracking.uri}
