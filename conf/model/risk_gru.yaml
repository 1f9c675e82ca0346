# Neural comparison: GRU over the last 100 ms of front-end features (20 steps, every 5 ms).
name: risk_gru
kind: lightning
net: risk_gru
net_kwargs:
  hidden_size: 32
  fc_sizes: [32]
class_weight: [1.0, 1.2, 2.0]
lr: 3.0e-3
weight_decay: 0.0
window: {history: 20, stride: 5}
