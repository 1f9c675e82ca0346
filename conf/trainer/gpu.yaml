defaults:
  - cpu
accelerator: gpu
devices: 1
deterministic: false
precision: 32-true
