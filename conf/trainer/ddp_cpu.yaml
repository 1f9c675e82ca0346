# DDP on two CPU processes (gloo), to check multi-process training on a laptop / CI.
defaults:
  - cpu
accelerator: cpu
devices: 2
strategy: ddp_spawn
deterministic: false
