# Data-scaling study of palpation Table II (pipelines/data_scaling.py): the default model and the strongest
# trivial baseline of the table, and the default model without video (Table III's no_video), trained on 25 / 50 /
# 100 % of every fold's training recordings.
experiment: palpation_table2
fractions: [0.25, 0.5, 1.0]
overrides:   # the rows of the study only (the other variants of the table are not needed here)
  - "~protocol.variants.Mean"
  - "~protocol.variants.Ridge-Grey8"
  # the same network without the video (Table III's no_video): how the video's share moves with the recordings
  - "+protocol.variants.NoVideo-BiLSTM={overrides:['model.backbone=efficientnet_lite0','model.weights=imagenet','model.temporal=bilstm','model.inputs.video=false']}"
metric: {name: "R² Fz", higher_is_better: true}
rows:
  Lite0-BiLSTM (ImageNet): {column: r2_fz, fold_prefix: "Lite0-BiLSTM/"}
  Lite0-BiLSTM without video: {column: r2_fz, fold_prefix: "NoVideo-BiLSTM/"}
  Ridge-IMU (baseline): {column: r2_fz, fold_prefix: "Ridge-IMU/"}
