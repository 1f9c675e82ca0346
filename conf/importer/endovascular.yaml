# Real endovascular recordings listed in an index CSV (datasets/endovascular/importer.py): per recording its
# metadata (phantom, phantom_kind, phantom_index, case, style, optional success) and the paths of its frames
# (video file or folder), action log CSV (time, action) and force CSV (time, force, mode), relative to the index;
# with preprocess: canny also the target (target_x_px, target_y_px, target_radius_px) and a centre-line CSV
# (centreline: columns x_px, y_px), in the source frame's pixels (a recording without them is refused).
#   python -m datasets.import_recordings dataset=endovascular importer=endovascular importer.files=raw/endovascular/index.csv
family: endovascular
files: raw/endovascular/index.csv
out: ${paths.data_dir}/endovascular_imported.h5
settings:
  frame_hw: [64, 64]
  preprocess: canny            # canny (the paper's contours) | grey
  canny: [40, 110]
  raw_scale: 4                 # Canny at 4 x frame_hw, then max-pooled to frame_hw: the simulator's preprocessing (render.raw_scale)
  force_rate_hz: 90.0          # the force-mode network's rate; a steady log at another rate is resampled, an irregular one refused
  video_rate_hz: 30.0          # when the frames are a video rather than one image per action
  time_format: s               # s | ms | us | a strftime pattern
  force_scale: 1.0             # factor to N
  action_columns: {time: time, action: action}
  force_columns: {time: time, force: force, mode: mode}
  text: {delimiter: ",", header: true, comment: "#", strip_trailing: ""}
  frame_encoding: {kind: png}
