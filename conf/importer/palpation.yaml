# Palpation recordings listed in an index CSV (datasets/palpation/importer.py): per recording its
# metadata and the paths of its video (file or folder of frames), IMU, kinematics and force files.
#   python -m datasets.import_recordings dataset=palpation importer=palpation importer.files=raw/palpation/index.csv
#   a robot lab (kinematics, no IMU; millisecond force clock; tab-separated):
#   ... importer.settings.text.delimiter=whitespace importer.settings.time_units.force=ms
family: palpation
files: raw/palpation/index.csv   # the index CSV, or a list of globs of index CSVs
exclude: []                      # globs of index files to leave out
out: ${paths.data_dir}/palpation_imported.h5
settings:
  frame_size: null            # null: the recorded size (up to max_frame_side); an int (square) or [H, W] resizes every frame
  # with frame_size null, frames whose longer side exceeds this are scaled down to it, aspect kept, and the import logs
  # both sizes; null keeps any size. 128: the training resamples whole recordings as float32 (60 s of 30 fps at
  # 128 x 171 px is 0.5 GB), and the ImageNet encoder resizes to its input anyway (model.backbone input size)
  max_frame_side: 128
  frame_encoding: raw         # raw | png | jpeg | video_ref, or {kind: jpeg, quality: 95} (datasets/store/frames.py);
                              # video_ref keeps the video file's path (+ size, mtime) and frame indices and decodes
                              # frames from it on demand (the video must stay where it was; a change is refused)
  frame_exclude: []           # globs of image files in a frame folder to leave out, e.g. ['*_thumb.png']
  video_rate_hz: 30.0         # frames timed by index (no frame_times file), and the rate of the 'frame' time unit
  force_rate_hz: 1000.0       # a headerless single-column (Fz) force file, or force_columns.time=null
  imu_rate_hz: 500.0          # only with imu_columns.time=null (a file with a header but no time column is refused)
  kinematics_rate_hz: 100.0   # only with kinematics_columns.time=null
  duration_tolerance_s: 0.5   # streams of one recording may differ this much
  force_scale: 1.0            # factor to N
  # unit of each stream's time column: s | ms | us | frame (a frame index, timed at video_rate_hz)
  time_units: {force: s, imu: s, kinematics: s, frames: s}
  frame_time_column: 0        # column of a frame_times file (name or 0-based index; header detected)
  text:                       # every text file (datasets.store.tabular.TextFormat); the header is detected
    delimiter: ","            # one character, or whitespace (runs of blanks / tabs)
    comment: "#"              # lines starting with it are skipped (blank lines always are); null keeps every line
    strip_trailing: ""        # characters stripped from the end of every line, e.g. "\\" for a trailing backslash
  # names or 0-based indices; time: null times the rows at the stream's rate (a deliberate choice)
  force_columns: {time: time, fx: fx, fy: fy, fz: fz}
  imu_columns:
    time: time
    left: [left_ax, left_ay, left_az, left_gx, left_gy, left_gz, left_mx, left_my, left_mz]
    right: [right_ax, right_ay, right_az, right_gx, right_gy, right_gz, right_mx, right_my, right_mz]
  kinematics_columns:         # any named columns: position, orientation, velocity (channels: null = all but time and the force columns;
                              # a force column among the inputs, of any stream, is refused: it would leak the target)
    time: time
    channels: null
  filename_pattern: null      # regex on the force file's stem; named groups fill empty index columns, e.g. "(?P<operator>O\\d+)_(?P<tissue>T\\d+)"
