# Constant-velocity Kalman filter on |F| over the history, extrapolated over the horizon.
name: kalman
family: scleral
net: kalman_forecast
net_kwargs:
  accel_psd: 1.0e4   # white-acceleration PSD, mN^2 / s^3 (picked from 1e3, 1e4, 5e4, 2e5 on the default size)
  meas_var: 9.0      # measurement variance, mN^2 (FBG noise ~ 2.3 mN RMS)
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
