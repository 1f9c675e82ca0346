# Palpation recordings listed in an index CSV (datasets/palpation/importer.py): per recording its
# metadata and the paths of its video (file or folder of frames), IMU CSV and force CSV.
#   python -m datasets.import_recordings dataset=palpation importer=palpation importer.files=raw/palpation/index.csv
family: palpation
files: raw/palpation/index.csv
out: ${paths.data_dir}/palpation_imported.h5
settings:
  frame_size: 64              # frames are resized at import
  video_rate_hz: 30.0         # for frames aligned by index (no frame_times file)
  force_rate_hz: 1000.0       # for a headerless single-column (Fz) force file
  imu_rate_hz: 500.0          # for an IMU file without a time column
  duration_tolerance_s: 0.5   # streams of one recording may differ this much
  force_scale: 1.0            # factor to N
  force_columns: {time: time, fx: fx, fy: fy, fz: fz}
  imu_columns:
    left: [left_ax, left_ay, left_az, left_gx, left_gy, left_gz, left_mx, left_my, left_mz]
    right: [right_ax, right_ay, right_az, right_gx, right_gy, right_gz, right_mx, right_my, right_mz]
