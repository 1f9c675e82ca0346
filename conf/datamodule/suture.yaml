# The suture fold data (datasets/suture/datamodule.py), chosen with the dataset; the adapter adds the store,
# the fold's recording ids and, where model.input_hw is null, the stored frame size.
_target_: datasets.suture.datamodule.SutureDataModule
_partial_: true
_convert_: all
rig:                           # the tool position normalised by the robot's fixed travel (mm), never by the data
  _target_: datasets.suture.datamodule.Rig
  origin_mm: ${dataset.rig.origin_mm}
  travel_mm: ${dataset.rig.travel_mm}
input_hw: ${model.input_hw}    # the encoders' input (H, W); null: the stored frame size
batch_size: ${dataset.loader.batch_size}
frames_per_epoch: ${model.encoder.frames_per_epoch}
frame_cache_mb: ${oc.select:dataset.loader.frame_cache_mb,1024}
augment:                       # the paper's augmentations, training frames only (datasets/suture/augment.py)
  _target_: datasets.suture.augment.AugmentSpec
  crop_area: [0.5, 1.0]
  crop_ratio: [0.5, 1.5]
  brightness: 0.125
  saturation: [0.5, 1.5]
  contrast: [0.5, 1.5]
  hue: 0.2
  enabled: true
