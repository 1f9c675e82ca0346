monitor: val_loss
mode: min
early_stopping_patience: 8
