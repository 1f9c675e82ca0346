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
        - core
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
      paths.metrics_file=studies/runs/suture_imagenet/reports/metrics.json paths.headline_file=studies/runs/suture_imagenet/reports/headline.json
      && python evaluate.py dataset=suture mode=tables size=${size} name=suture_table2_imagenet
      paths.report_dir=studies/reports/suture_imagenet
    deps:
      - core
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
      paths.metrics_file=studies/runs/scleral_kfold/reports/$e/metrics.json paths.headline_file=studies/runs/scleral_kfold/reports/$e/headline.json & pids="$pids $!"; done;
      for p in $pids; do wait $p || exit 1; done'
      && python evaluate.py dataset=scleral mode=tables size=${size}
      "tables.experiments=[scleral_kfold_lstm_h500,scleral_kfold_threshold_tuned_h500]" tables.runs_dir=studies/runs/scleral_kfold/reports
      paths.report_dir=studies/reports/scleral_kfold
    deps:
      - core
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
      paths.metrics_file=studies/runs/palpation_backbones/reports/metrics.json paths.headline_file=studies/runs/palpation_backbones/reports/headline.json
      && python evaluate.py dataset=palpation mode=tables size=${size} name=palpation_table2_backbones
      paths.report_dir=studies/reports/palpation_backbones
    deps:
      - core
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
  # Palpation Tables III and IV: the ablation of the pre-registered model (without Young's modulus, IMU, video; video
  # alone) and the unseen-tissue study (leave one tissue out, three-axis forces), each with the trivial baselines on its
  # folds, two at a time on the 2 cores (~4 min); their tables regenerated from mlflow
  palpation_studies:
    wdir: ..
    cmd: >-
      sh -c 'for e in palpation_table3 palpation_table4; do
      python train.py experiment=$e size=${size} trainer.enable_progress_bar=false
      paths.checkpoint_dir=studies/runs/palpation_studies/checkpoints/$e paths.report_dir=studies/runs/palpation_studies/reports/$e
      paths.metrics_file=studies/runs/palpation_studies/reports/$e/metrics.json paths.headline_file=studies/runs/palpation_studies/reports/$e/headline.json & pids="$pids $!"; done;
      for p in $pids; do wait $p || exit 1; done'
      && python evaluate.py dataset=palpation mode=tables size=${size} "tables.experiments=[palpation_table3,palpation_table4]"
      paths.report_dir=studies/reports/palpation_studies
    deps:
      - core
      - data/palpation_${size}.h5
      - train.py
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf
    outs:
      - studies/runs/palpation_studies
      - studies/reports/palpation_studies
  # Perforation: the GRU comparison (a GRU over 100 ms of the paper's features, class offsets tuned on validation) and
  # Table I's force-only ablation (the paper's SVM on f_hat, df_hat only), two at a time (~3 min); their comparison table
  # beside Table I and the force-ratio rule of the main chain, regenerated from mlflow
  perforation_models:
    wdir: ..
    cmd: >-
      sh -c 'for e in perforation_gru perforation_svm_force_only; do
      python train.py experiment=$e size=${size} trainer.enable_progress_bar=false
      paths.checkpoint_dir=studies/runs/perforation_models/checkpoints/$e paths.report_dir=studies/runs/perforation_models/reports/$e
      paths.metrics_file=studies/runs/perforation_models/reports/$e/metrics.json paths.headline_file=studies/runs/perforation_models/reports/$e/headline.json & pids="$pids $!"; done;
      for p in $pids; do wait $p || exit 1; done'
      && python evaluate.py dataset=perforation mode=tables size=${size}
      "tables.experiments=[perforation_table1,perforation_gru,perforation_svm_force_only,perforation_force_ratio]"
      paths.report_dir=studies/reports/perforation_models
    deps:
      - core
      - data/perforation_${size}.h5
      - reports/metrics/perforation_table1.json
      - reports/metrics/perforation_force_ratio.json
      - train.py
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf
    outs:
      - studies/runs/perforation_models
      - studies/reports/perforation_models
  # Table 1's "case data" rows: a network pair per case group trained on that group's demonstrations beside the multi-data
  # pair trained the same way (experiment=endovascular_case_data, holdout of phantom instance 0), and their closed loop on
  # the main study's test phantoms and seeds (common random numbers): cnn_case, cnn_multi and the force-threshold variant
  # (cnn_multi_threshold, case III only); ~6 min on 2 cores
  endovascular_case_data:
    wdir: ..
    cmd: >-
      python train.py experiment=endovascular_case_data size=${size} trainer.enable_progress_bar=false
      paths.root=studies/runs/endovascular_case_data paths.data_dir=data
      && python evaluate.py dataset=endovascular mode=navigation size=${size} progress=false name=endovascular_case_data_navigation
      paths.root=studies/runs/endovascular_case_data paths.data_dir=data paths.report_dir=studies/reports/endovascular_case_data
      navigation.experiment=endovascular_case_data
      "navigation.conditions=[cnn_case,cnn_multi,cnn_multi_threshold]"
    deps:
      - core
      - data/endovascular_${size}.h5
      - train.py
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf
    outs:
      - studies/runs/endovascular_case_data
      - studies/reports/endovascular_case_data
  # The endovascular offline accuracy table over every held-out vessel model: the multi-data networks trained once per
  # phantom instance left out (experiment=endovascular_logo; fold out_0 is the main chain's holdout), ~3 min on one core;
  # the table regenerated from mlflow
  endovascular_logo:
    wdir: ..
    cmd: >-
      python train.py experiment=endovascular_logo size=${size} trainer.enable_progress_bar=false
      paths.checkpoint_dir=studies/runs/endovascular_logo/checkpoints paths.report_dir=studies/runs/endovascular_logo/reports
      paths.metrics_file=studies/runs/endovascular_logo/reports/metrics.json paths.headline_file=studies/runs/endovascular_logo/reports/headline.json
      && python evaluate.py dataset=endovascular mode=tables size=${size} "tables.experiments=[endovascular_logo]"
      tables.navigation_episodes=null paths.report_dir=studies/reports/endovascular_logo
    deps:
      - core
      - data/endovascular_${size}.h5
      - train.py
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf
    outs:
      - studies/runs/endovascular_logo
      - studies/reports/endovascular_logo
