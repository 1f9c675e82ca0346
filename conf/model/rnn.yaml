# Plain (Elman, tanh) RNN baseline with the same head as the LSTM.
name: rnn
net: rnn
net_kwargs:
  hidden_size: 100
  fc_sizes: [100, 100]
lr: 2.0e-5
weight_decay: 0.0
pos_weight: null
