# Constant-velocity Kalman filter on |F| over the history, extrapolated over the horizon.
name: kalman
family: scleral
net: kalman_forecast
net_kwargs:
  accel_psd: 1.0e4   # white-acceleration PSD, mN^2 / s^3: replaced by the value tune.grid picks on validation
  meas_var: 9.0      # measurement variance, mN^2 (FBG noise ~ 2.3 mN RMS)
tune:                # the process noise with the best window F1 on the fold's validation recordings; the alarm
  grid:              # level stays the labelling rule (the forecast above 160 mN for > 10 % of the horizon)
    accel_psd: [1.0e2, 3.0e2, 1.0e3, 1.0e4, 5.0e4, 2.0e5]   # 1e2, 3e2 added 2026-12-22 when 1e3, then the lowest, was chosen; with the stratified validation split (2026-12-23) 1e4 is chosen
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
