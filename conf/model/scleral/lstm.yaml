# The paper's network: one LSTM layer of 100 (tanh), two FC of 100, sigmoid output, BCE, Adam 2e-5.
name: lstm
family: scleral
net: lstm
net_kwargs:
  hidden_size: 100
  fc_sizes: [100, 100]
lr: 2.0e-5
weight_decay: 0.0
pos_weight: null
module:                # the LightningModule; the adapter adds what the data decides (net_kwargs of the task, n_features, task)
  _target_: models.scleral.warning_module.WarningModule
  _convert_: all
  net: ${model.net}
  lr: ${model.lr}
  weight_decay: ${model.weight_decay}
  pos_weight: ${model.pos_weight}
