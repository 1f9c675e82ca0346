monitor: val_loss
mode: min
early_stopping_patience: 8
# Further Lightning callbacks of every fit, name -> a _target_ node (the lightning-hydra-template way), e.g.
# '+callbacks.extra.lr={_target_: lightning.pytorch.callbacks.LearningRateMonitor}'; added after the checkpoint,
# convergence record and early stopping above (pipelines/trainer.py build_trainer).
extra: {}
