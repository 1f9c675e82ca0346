# simulate -> train (each experiment) -> replay (closed loop, Tables I-III) -> tables (from mlflow)
stages:
  simulate:
    cmd: python -m datasets.simulate dataset=scleral size=${size}
    deps:
      - datasets/simulate.py
      - datasets/store
      - datasets/scleral/simulator.py
      - datasets/scleral/fbg.py
      - datasets/scleral/generate.py
      - datasets/scleral/schema.py
      - conf/dataset/scleral.yaml
    params:
      - size
    outs:
      - data/scleral_${size}.h5
      - data/scleral_${size}.manifest.csv

  train:
    foreach:
      - scleral_lstm_h500
      - scleral_lstm_h250
      - scleral_rnn_h500
      - scleral_kalman_h500
      - scleral_threshold_h500
      - scleral_kfold_lstm_h500
    do:
      cmd: python train.py experiment=${item} size=${size} trainer.enable_progress_bar=false ${train_overrides}
      deps:
        - data/scleral_${size}.h5
        - train.py
        - datasets
        - models
        - pipelines
        - conf/train.yaml
        - conf/dataset
        - conf/model
        - conf/protocol
        - conf/trainer
        - conf/callbacks
        - conf/experiment/${item}.yaml
      params:
        - size
      outs:
        - checkpoints/${item}
        - reports/${item}
      metrics:
        - reports/metrics/${item}.json:
            cache: false

  replay:
    cmd: python evaluate.py mode=replay size=${size} replay.reps=${replay_reps} replay.users=[${replay_users}]
    deps:
      - checkpoints/scleral_lstm_h250
      - checkpoints/scleral_lstm_h500
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf/evaluate.yaml
    params:
      - replay_reps
      - replay_users
    outs:
      - reports/scleral_replay
    metrics:
      - reports/metrics/scleral_replay.json:
          cache: false

  tables:
    cmd: python evaluate.py mode=tables size=${size}
    deps:
      - reports/metrics/scleral_lstm_h500.json
      - reports/metrics/scleral_lstm_h250.json
      - reports/metrics/scleral_rnn_h500.json
      - reports/metrics/scleral_kalman_h500.json
      - reports/metrics/scleral_threshold_h500.json
      - reports/metrics/scleral_kfold_lstm_h500.json
      - reports/metrics/scleral_replay.json
      - evaluate.py
      - pipelines/reports.py
    outs:
      - reports/scleral_tables
