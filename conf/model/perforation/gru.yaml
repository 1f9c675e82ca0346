# Neural comparison: GRU over the last 100 ms of front-end features (20 steps, every 5 ms).
name: risk_gru
family: perforation
net: risk_gru
net_kwargs:
  hidden_size: 32
  fc_sizes: [32]
class_weight: [1.0, 1.2, 2.0]
lr: 3.0e-3
weight_decay: 0.0
window: {history_s: 0.1, stride_s: 0.005}   # seconds, at the store's rate: 20 steps of 5 samples at 1 kHz
module:                # the adapter adds n_features, n_classes, task and front_end from the data
  _target_: models.perforation.risk_classifier.RiskClassifierModule
  _convert_: all
  net: ${model.net}
  net_kwargs: ${model.net_kwargs}
  class_weight: ${model.class_weight}
  lr: ${model.lr}
  weight_decay: ${model.weight_decay}
