# The endovascular paper's networks (models/endovascular/), trained side by side in one fold:
#   action           the action probability estimator: 8 conv (3x3, ReLU), max-pool after conv 1, 2, 5, FC hidden -> 5 logits,
#                    softmax; cross-entropy; Adam lr 0.005 x 0.909 per training step down to 1e-4 (the paper); batch 32
#   force            the force-mode recogniser: 2 conv1d over the last M = 50 force values, the current value fed again into FC1 (Eq. 4),
#                    FC2, softmax over normal / abnormal; the same optimiser
#   force_threshold  the trivial baseline of the force mode: abnormal when the current force >= a threshold fitted on the training windows
name: cnn
family: endovascular
stages: [action, force, force_threshold]
action:
  input_hw: [64, 64]      # network input (the stored image is resized); CPU size, the paper's is not given
  channels: [8, 8, 16, 16, 16, 32, 32, 32]   # conv 1-8 (width for 2 CPU cores; e.g. [32, 32, 64, 64, 64, 128, 128, 128] on a GPU)
  hidden: 64
  n_actions: 5
  dropout: 0.2
  lr: 5.0e-3
  lr_decay: 0.909
  min_lr: 1.0e-4
  # the paper: x 0.909 every training step (step: the floor 1e-4 after 42 of the ~380 CPU-budget steps, the network then
  # learns little); epoch: x 0.909 every epoch (chosen on the validation balanced accuracy; a deviation for the CPU budget)
  lr_interval: epoch
  weight_decay: 0.0
  # CE class weights of the five actions (not in the paper; the combined actions are ~1 % of the images): none = plain CE,
  # balanced = n / (5 n_c) of the fold's training images, sqrt = its square root (milder); chosen on validation balanced accuracy
  class_weight: none
  module:                 # the stage's LightningModule; the adapter adds class_weight (the fold's weights of the kind above)
    _target_: models.endovascular.module.ActionModule
    _convert_: all
    input_hw: ${model.action.input_hw}
    channels: ${model.action.channels}
    hidden: ${model.action.hidden}
    n_actions: ${model.action.n_actions}
    dropout: ${model.action.dropout}
    lr: ${model.action.lr}
    lr_decay: ${model.action.lr_decay}
    min_lr: ${model.action.min_lr}
    lr_interval: ${model.action.lr_interval}
    weight_decay: ${model.action.weight_decay}
force:
  window: 50              # M (90 Hz)
  channels: [8, 16]
  kernel: 5
  fc: [32, 16]
  class_weight: balanced  # abnormal windows are rare: n / (2 n_c) from the training windows (not in the paper; none = plain CE)
  lr: 5.0e-3
  lr_decay: 0.909
  min_lr: 1.0e-4
  lr_interval: epoch      # the paper decays per step; per step the rate hit its 1e-4 floor after 42 of 384 steps (89 % of training at the floor)
  weight_decay: 0.0
  module:                 # the stage's LightningModule; the adapter adds class_weight (balanced: the fold's) and the force statistics
    _target_: models.endovascular.module.ForceModeModule
    _convert_: all
    window: ${model.force.window}
    channels: ${model.force.channels}
    kernel: ${model.force.kernel}
    fc: ${model.force.fc}
    lr: ${model.force.lr}
    lr_decay: ${model.force.lr_decay}
    min_lr: ${model.force.min_lr}
    lr_interval: ${model.force.lr_interval}
    weight_decay: ${model.force.weight_decay}
