# Plain (Elman, tanh) RNN baseline with the same head as the LSTM.
name: rnn
family: scleral
net: rnn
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
