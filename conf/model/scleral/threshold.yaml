# Instantaneous threshold (the paper's condition C1): warn when the current |F| is above the unsafe
# threshold itself (zero lead by construction: it is kept as the paper's C1, not as a baseline).
name: threshold
family: scleral
net: instant_threshold
net_kwargs:
  threshold_mN: ${dataset.label.threshold_mN}
  scale_mN: 5.0
lr: 0.0
weight_decay: 0.0
pos_weight: null
module:                # the LightningModule; the adapter adds what the data decides (net_kwargs of the task, n_features, task)
  _target_: models.scleral.warning_module.WarningModule
  _convert_: all
  net: ${model.net}
  lr: ${model.lr}
  weight_decay: ${model.weight_decay}
  pos_weight: ${model.pos_weight}
