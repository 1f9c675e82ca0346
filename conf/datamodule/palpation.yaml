# The palpation fold datamodule (chosen with the dataset): the streams at the common rate, the
# model's inputs, frozen backbone features from the cache (or frames when fine-tuning); the adapter
# adds the store and the fold's recording ids.
_target_: datasets.palpation.datamodule.PalpationDataModule
_partial_: true
_convert_: all
spec:
  _target_: datasets.palpation.sequences.SequenceSpec
  rate_hz: ${dataset.resample_hz}
  duration_tolerance_s: ${dataset.duration_tolerance_s}
  outputs: ${model.outputs}
inputs:                      # model.inputs: the flags {video, imu, modulus, kinematics, grey}
  _target_: datasets.palpation.datamodule.inputs_from_config
  node: ${model.inputs}
backbone: ${model.backbone}
weights: ${model.weights}
input_size: ${model.input_size}
cache_dir: ${dataset.feature_cache}
batch_size: ${dataset.loader.batch_size}
progress: ${oc.select:trainer.enable_progress_bar,true}
video_norm: ${model.video_norm}
finetune: ${model.finetune.enabled}
# processes that encode a cold feature cache (each recording whole by one of them, so the features are the same
# bytes for any count; 2: the 2 cores of the CPU budget, a warm cache costs nothing)
feature_workers: 2
