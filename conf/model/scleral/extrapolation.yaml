# Trivial baseline: least-squares line through the last fit_ms of |F| (history samples 25 ms apart),
# extrapolated over the horizon; warns when the line is above the level for more than the label's
# fraction of the horizon. The level is tuned on the fold's validation recordings (best window F1).
name: extrapolation
family: scleral
net: linear_extrapolation
net_kwargs:
  fit_ms: 100        # replaced by the value tune.grid picks on validation
  scale_mN: 5.0
tune:
  level: f1
  grid:              # the fitted span: longer averages the FBG noise (~2.3 mN), shorter follows a 0.3 s ramp
    fit_ms: [100, 200, 300]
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
