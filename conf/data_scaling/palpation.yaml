# Data-scaling study of palpation Table II (pipelines/data_scaling.py): the default model and the strongest
# trivial baseline of the table, trained on 25 / 50 / 100 % of every fold's training recordings.
experiment: palpation_table2
fractions: [0.25, 0.5, 1.0]
overrides:   # the two rows only (the other variants of the table are not needed here)
  - "~protocol.variants.Dense-BiLSTM"
  - "~protocol.variants.Res-BiLSTM"
  - "~protocol.variants.Mobile-BiLSTM"
  - "~protocol.variants.DenseNet"
  - "~protocol.variants.Dense-LSTM"
  - "~protocol.variants.Mean"
  - "~protocol.variants.Ridge-Grey8"
metric: {name: "R² Fz", higher_is_better: true}
rows:
  Lite0-BiLSTM (ImageNet): {column: r2_fz, fold_prefix: "Lite0-BiLSTM/"}
  Ridge-IMU (baseline): {column: r2_fz, fold_prefix: "Ridge-IMU/"}
