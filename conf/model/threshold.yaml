# Instantaneous threshold (the paper's condition C1): warn when the current |F| is above it.
name: threshold
net: instant_threshold
net_kwargs:
  threshold_mN: ${dataset.label.threshold_mN}
  scale_mN: 5.0
lr: 0.0
weight_decay: 0.0
pos_weight: null
