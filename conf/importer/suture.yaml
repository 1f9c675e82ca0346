# Suture sequences listed in an index CSV (datasets/suture/importer.py): per sequence its metadata
# (skin, condition, view_deg, optional sequence / target_n) and the paths of its video (file or
# folder of frames), force CSV (load cell) and tool-pose CSV (robot), relative to the index.
#   python -m datasets.import_recordings dataset=suture importer=suture importer.files=raw/suture/index.csv
family: suture
files: raw/suture/index.csv
out: ${paths.data_dir}/suture_imported.h5
settings:
  frame_hw: [240, 320]          # frames are resized at import (the paper: 640 x 480 -> 320 x 240)
  video_rate_hz: 60.0           # for frames without a frame_times file
  time_format: s                # s | ms | us | a strftime pattern (force and pose files)
  frame_time_format: null       # of the frame_times files (null: time_format); converted to s and re-zeroed at the first frame
  time_tolerance_s: 0.05
  force_scale: 1.0              # factor to N
  pose_scale: 1.0               # factor to mm
  force_columns: {time: time, force: force}
  pose_columns: {time: time, x: x, y: y, z: z}
  text: {delimiter: ",", header: true, comment: "#", strip_trailing: ""}
  frame_encoding: {kind: jpeg, quality: 95}
