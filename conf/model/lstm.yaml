# The paper's network: one LSTM layer of 100 (tanh), two FC of 100, sigmoid output, BCE, Adam 2e-5.
name: lstm
net: lstm
net_kwargs:
  hidden_size: 100
  fc_sizes: [100, 100]
lr: 2.0e-5
weight_decay: 0.0
pos_weight: null
