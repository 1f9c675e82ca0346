# Data-parallel training across devices (GPUs, or CPU processes with the gloo backend).
defaults:
  - cpu
accelerator: auto
devices: 2
strategy: ddp
deterministic: false
