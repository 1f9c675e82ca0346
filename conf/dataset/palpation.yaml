# Palpation forces from endoscope video, IMUs and tissue stiffness (papers/palpation-visual-inertial).
name: palpation
family: palpation
run_name: ${dataset.name}_${model.name}
store: ${paths.data_dir}/palpation_${size}.h5
simulate_if_missing: true
feature_cache: ${paths.data_dir}/feature_cache    # backbone features, once per (backbone, weights, input, store, recording)
resample_hz: 6.0              # every stream is Fourier-resampled to this rate (360 points per 60 s)
duration_tolerance_s: 0.5     # streams of one recording may differ this much in duration
report_experiments: [palpation_table2]   # Tables III and IV (ablation, unseen tissue): studies/dvc.yaml
optimize_metric: val/r2_fz.mean   # what train.py returns to a sweeper: R² on the validation recordings

simulate:
  seed: 0
  operators: [O1, O2, O3, O4]
  kinematics: false   # true: the store carries the tools' logged pose too (tip position and velocity, 12 channels)

# per_cell: recordings per task and tissue (spread over the operators); paper: 20, 10 bimanual on T150
sizes:
  smoke: {per_cell: 2, duration_s: 6, frame_size: 32}
  default: {per_cell: 8, duration_s: 12, frame_size: 32}
  paper: {per_cell: 20, bimanual_t150: 10, duration_s: 60, frame_size: 64}

loader:
  batch_size: 4      # recordings (whole sequences) per batch

plots:
  crop_s: 10          # seconds of each recording in the ground-truth vs prediction plots
