_target_: lightning.Trainer
accelerator: cpu
devices: 1
max_epochs: 30
max_steps: -1          # budget in optimiser steps as well (-1: none); whichever of max_steps / max_epochs comes first ends the fit
min_steps: null        # early stopping never ends a fit before this many optimiser steps (nor before min_epochs)
min_epochs: null
deterministic: true
log_every_n_steps: 10
enable_progress_bar: null   # null: a progress bar when stderr is a terminal, none in a redirected log (true / false force it)
enable_model_summary: false
gradient_clip_val: 1.0
