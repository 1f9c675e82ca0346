# The endovascular fold data (datasets/endovascular/datamodule.py), chosen with the dataset; the adapter
# adds the store and the fold's recording ids.
_target_: datasets.endovascular.datamodule.EndovascularDataModule
_partial_: true
_convert_: all
# train_cases: the training data of the fold's networks - case names ("I(a)") or case groups ("I" = I(a) + I(b));
# null = every case (the study's variants set it: case I data, case II data, case III data, multi-data).
train_cases: null
input_hw: ${model.action.input_hw}   # the action network's input: the stored image is resized to it
n_actions: ${model.action.n_actions}
seed: ${seed}
augment:                  # the paper's 15x augmentation of the training images only, after the split (augment.py)
  _target_: datasets.endovascular.augment.AugmentSpec
  copies: 15              # samples per original training image in the pool (the original + 14 transformed copies)
  flip_p: 0.5             # horizontal flip
  max_rotation_deg: 15.0  # rotation U(-15, 15) deg about the image centre (the paper gives no range)
  noise_sd: 8.0           # additive Gaussian noise, grey levels (the paper gives no SD)
  enabled: true
action_successful_only: true   # the action network trains / validates on the demonstrations that reached their target (test: all)
batch_size: 32            # the paper: 32 (action images)
eval_batch_size: 256
samples_per_epoch: 1024   # training images drawn from the augmented pool per epoch (0: the whole pool); CPU budget (default store: 3.7k images, 56k in the pool)
force:                    # the force-mode windows
  _target_: datasets.endovascular.datamodule.ForceWindowSpec
  window: ${model.force.window}   # M values ending at the current sample
  train_step: 3           # a training force window every 3 samples at 90 Hz (neighbours are nearly identical)
  eval_step: 1            # every test window is scored
force_batch_size: 128     # force windows per batch (many more windows than images at 90 Hz)
force_windows_per_epoch: 4096   # (default store: 24k training windows)
force_balanced_sampling: false  # true: normal and abnormal windows drawn equally often (the CNN then fits its training windows
                                # perfectly but generalises worse: force bal. acc. 0.57 vs 0.71 on the held-out phantoms, default size)
