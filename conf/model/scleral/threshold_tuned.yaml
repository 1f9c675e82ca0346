# Trivial baseline: warn when the current |F| exceeds a level; the level is the cut of |F| with the best
# window F1 against the label on the fold's validation recordings (pipelines/families/scleral/tuning.py).
name: threshold_tuned
family: scleral
net: instant_threshold
net_kwargs:
  threshold_mN: ${dataset.label.threshold_mN}
  scale_mN: 5.0
tune:
  level: f1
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
