# Heavier studies, outside the default chain (`make repro` does not run them):  dvc repro studies/dvc.yaml
# Data scaling (pipelines/data_scaling.py): the main model and the strongest trivial baseline of a family's main
# table on 25 / 50 / 100 % of every fold's training recordings; one table and one figure per family, in
# studies/reports/<family>/ (the runs' checkpoints and reports in studies/runs/<family>/, mlflow as every run).
stages:
  data_scaling:
    foreach: [palpation, suture]
    do:
      wdir: ..
      cmd: python -m pipelines.data_scaling spec=conf/data_scaling/${item}.yaml size=${size} train=true
      deps:
        - data/${item}_${size}.h5
        - train.py
        - datasets
        - models
        - pipelines
        - conf
      outs:
        - studies/runs/${item}
        - studies/reports/${item}
  # Table 2 with both encoders: the paper's from-scratch light Inception-ResNet-v2 and the ImageNet Lite0 encoder
  # fine-tuned end to end (experiment=suture_table2_imagenet, ~10 min on 2 cores), its tables regenerated from mlflow
  suture_imagenet:
    wdir: ..
    cmd: >-
      python train.py experiment=suture_table2_imagenet size=${size} trainer.enable_progress_bar=false
      paths.checkpoint_dir=studies/runs/suture_imagenet/checkpoints paths.report_dir=studies/runs/suture_imagenet/reports
      paths.metrics_file=studies/runs/suture_imagenet/reports/metrics.json
      && python evaluate.py dataset=suture mode=tables size=${size} name=suture_table2_imagenet
      paths.report_dir=studies/reports/suture_imagenet
    deps:
      - data/suture_${size}.h5
      - train.py
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf
    outs:
      - studies/runs/suture_imagenet
      - studies/reports/suture_imagenet
  # The scleral 5-fold cross-validation over trials (all users): the LSTM 500 ms ahead and the tuned threshold,
  # ~5 min on 2 cores beside each other; its model-comparison table regenerated from mlflow
  scleral_kfold:
    wdir: ..
    cmd: >-
      sh -c 'pids=""; for e in scleral_kfold_lstm_h500 scleral_kfold_threshold_tuned_h500; do
      python train.py experiment=$e size=${size} trainer.enable_progress_bar=false
      paths.checkpoint_dir=studies/runs/scleral_kfold/checkpoints/$e paths.report_dir=studies/runs/scleral_kfold/reports/$e
      paths.metrics_file=studies/runs/scleral_kfold/reports/$e/metrics.json & pids="$pids $!"; done;
      for p in $pids; do wait $p || exit 1; done'
      && python evaluate.py dataset=scleral mode=tables size=${size}
      "tables.experiments=[scleral_kfold_lstm_h500,scleral_kfold_threshold_tuned_h500]" paths.report_dir=studies/reports/scleral_kfold
    deps:
      - data/scleral_${size}.h5
      - train.py
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf
    outs:
      - studies/runs/scleral_kfold
      - studies/reports/scleral_kfold
  # Palpation Table II's backbones without offline ImageNet weights (random, seeded, frozen, at 32 px) beside the
  # default model and the baselines (experiment=palpation_table2_backbones, ~8 min on one core); tables from mlflow
  palpation_backbones:
    wdir: ..
    cmd: >-
      python train.py experiment=palpation_table2_backbones size=${size} trainer.enable_progress_bar=false
      paths.checkpoint_dir=studies/runs/palpation_backbones/checkpoints paths.report_dir=studies/runs/palpation_backbones/reports
      paths.metrics_file=studies/runs/palpation_backbones/reports/metrics.json
      && python evaluate.py dataset=palpation mode=tables size=${size} name=palpation_table2_backbones
      paths.report_dir=studies/reports/palpation_backbones
    deps:
      - data/palpation_${size}.h5
      - train.py
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf
    outs:
      - studies/runs/palpation_backbones
      - studies/reports/palpation_backbones
