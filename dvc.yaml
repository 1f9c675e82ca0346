# Scleral: simulate -> train (each experiment) -> replay (closed loop, Tables I-III) -> tables (from mlflow)
# Perforation: simulate_perforation -> train_perforation -> exploration (Table II) -> perforation_tables (Table I)
# Palpation: simulate_palpation -> train_palpation (Table II, features cached in data/feature_cache) -> palpation_tables
# Suture: simulate_suture -> train_suture (Tables 1 and 2, traces) -> suture_tables
# Endovascular: simulate_endovascular -> train_endovascular (offline accuracy) -> endovascular_dagger (BC + DAgger rounds) -> endovascular_navigation (closed loop: Table 1, case III) -> endovascular_tables
# Docs: docs_results writes the site's results pages (docs/results/, committed to git: cache false) from the report folders above
stages:
  simulate:
    cmd: python -m datasets.simulate dataset=scleral size=${size}
    deps:
      - core
      - datasets/simulate.py
      - datasets/plugins.py
      - datasets/seeding.py
      - datasets/parallel.py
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

  # The 5-fold cross-validation over trials (LSTM and tuned threshold) is in the studies pipeline (studies/dvc.yaml).
  # The networks and the trivial baselines, two experiments at a time on the 2 cores (torch on one thread each;
  # xargs -P 2: the stage fails when one of them does), the longest first so that neither core idles at the end
  # (the 500 ms LSTM on one core while the others follow on the other). The six estimator baselines (seconds of work
  # each) run one after another in one process, a Hydra multirun (-m experiment=a,b,...: a job's files and run are those
  # of its single run, pipelines/job_key.py), so they pay Python's ~12 s start-up once.
  train_scleral:
    cmd: >-
      sh -c 'printf "%s\n" scleral_lstm_h500 scleral_lstm_h250 scleral_oracle_h500 scleral_rnn_h500 scleral_kalman_h500,scleral_threshold_h500,scleral_threshold_tuned_h500,scleral_extrapolation_h500,scleral_threshold_tuned_h250,scleral_extrapolation_h250 |
      xargs -P 2 -I{} python train.py -m experiment={} size=${size} trainer.enable_progress_bar=false ${train_overrides}'
    deps:
      - core
      - data/scleral_${size}.h5
      - train.py
      - datasets
      - models
      - pipelines
      - conf/train.yaml
      - conf/dataset
      - conf/datamodule
      - conf/model
      - conf/protocol
      - conf/trainer
      - conf/callbacks
      - conf/experiment/base
      - conf/experiment/scleral_lstm_h500.yaml
      - conf/experiment/scleral_lstm_h250.yaml
      - conf/experiment/scleral_oracle_h500.yaml
      - conf/experiment/scleral_rnn_h500.yaml
      - conf/experiment/scleral_kalman_h500.yaml
      - conf/experiment/scleral_threshold_h500.yaml
      - conf/experiment/scleral_threshold_tuned_h500.yaml
      - conf/experiment/scleral_extrapolation_h500.yaml
      - conf/experiment/scleral_threshold_tuned_h250.yaml
      - conf/experiment/scleral_extrapolation_h250.yaml
    params:
      - size
    outs:
      - checkpoints/scleral_lstm_h500
      - reports/scleral_lstm_h500
      - checkpoints/scleral_lstm_h250
      - reports/scleral_lstm_h250
      - checkpoints/scleral_oracle_h500
      - reports/scleral_oracle_h500
      - checkpoints/scleral_rnn_h500
      - reports/scleral_rnn_h500
      - checkpoints/scleral_kalman_h500
      - reports/scleral_kalman_h500
      - checkpoints/scleral_threshold_h500
      - reports/scleral_threshold_h500
      - checkpoints/scleral_threshold_tuned_h500
      - reports/scleral_threshold_tuned_h500
      - checkpoints/scleral_extrapolation_h500
      - reports/scleral_extrapolation_h500
      - checkpoints/scleral_threshold_tuned_h250
      - reports/scleral_threshold_tuned_h250
      - checkpoints/scleral_extrapolation_h250
      - reports/scleral_extrapolation_h250
      - reports/metrics/scleral_lstm_h500.json
      - reports/metrics/scleral_lstm_h250.json
      - reports/metrics/scleral_oracle_h500.json
      - reports/metrics/scleral_rnn_h500.json
      - reports/metrics/scleral_kalman_h500.json
      - reports/metrics/scleral_threshold_h500.json
      - reports/metrics/scleral_threshold_tuned_h500.json
      - reports/metrics/scleral_extrapolation_h500.json
      - reports/metrics/scleral_threshold_tuned_h250.json
      - reports/metrics/scleral_extrapolation_h250.json
    metrics:
      - reports/metrics/headline/scleral_lstm_h500.json
      - reports/metrics/headline/scleral_lstm_h250.json
      - reports/metrics/headline/scleral_oracle_h500.json
      - reports/metrics/headline/scleral_rnn_h500.json
      - reports/metrics/headline/scleral_kalman_h500.json
      - reports/metrics/headline/scleral_threshold_h500.json
      - reports/metrics/headline/scleral_threshold_tuned_h500.json
      - reports/metrics/headline/scleral_extrapolation_h500.json
      - reports/metrics/headline/scleral_threshold_tuned_h250.json
      - reports/metrics/headline/scleral_extrapolation_h250.json

  replay:
    cmd: python evaluate.py mode=replay size=${size} replay.reps=${replay_reps} replay.users=[${replay_users}]
    deps:
      - core
      - checkpoints/scleral_lstm_h250
      - checkpoints/scleral_lstm_h500
      - reports/scleral_lstm_h500
      - data/scleral_${size}.h5
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf/evaluate.yaml
      - conf/studies/scleral.yaml
      - conf/dataset/scleral.yaml
    params:
      - replay_reps
      - replay_users
    outs:
      - reports/scleral_replay
      - reports/metrics/scleral_replay.json
    metrics:
      - reports/metrics/headline/scleral_replay.json

  tables:
    cmd: python evaluate.py mode=tables size=${size}
    deps:
      - core
      - reports/metrics/scleral_oracle_h500.json
      - reports/metrics/scleral_lstm_h500.json
      - reports/metrics/scleral_lstm_h250.json
      - reports/metrics/scleral_rnn_h500.json
      - reports/metrics/scleral_kalman_h500.json
      - reports/metrics/scleral_threshold_h500.json
      - reports/metrics/scleral_threshold_tuned_h500.json
      - reports/metrics/scleral_threshold_tuned_h250.json
      - reports/metrics/scleral_extrapolation_h500.json
      - reports/metrics/scleral_extrapolation_h250.json
      - reports/metrics/scleral_replay.json
      - reports/scleral_lstm_h500
      - reports/scleral_lstm_h250
      - reports/scleral_rnn_h500
      - reports/scleral_kalman_h500
      - reports/scleral_threshold_h500
      - reports/scleral_threshold_tuned_h500
      - reports/scleral_threshold_tuned_h250
      - reports/scleral_extrapolation_h500
      - reports/scleral_extrapolation_h250
      - reports/scleral_oracle_h500
      - data/scleral_${size}.h5
      - evaluate.py
      - pipelines/families/scleral
      - pipelines/metrics
      - pipelines/statistics.py
      - datasets/scleral
      - pipelines/tables.py
      - pipelines/tracking
      - pipelines/plots.py
      - conf/evaluate.yaml
      - conf/dataset/scleral.yaml
    outs:
      - reports/scleral_tables

  simulate_perforation:
    cmd: python -m datasets.simulate dataset=perforation size=${size}
    deps:
      - core
      - datasets/simulate.py
      - datasets/plugins.py
      - datasets/seeding.py
      - datasets/store
      - datasets/perforation/physics.py
      - datasets/perforation/simulator.py
      - datasets/perforation/generate.py
      - datasets/perforation/schema.py
      - conf/dataset/perforation.yaml
    params:
      - size
    outs:
      - data/perforation_${size}.h5
      - data/perforation_${size}.manifest.csv

  # Table I, the online detector, the contact-depth SVM, the force-ratio rule and its oracle ceilings, two experiments at a
  # time on the 2 cores (xargs -P 2: the stage fails when one of them does), the longest first so that neither core idles
  # at the end. The GRU comparison and the force-only ablation are a study (studies/dvc.yaml: perforation_models).
  train_perforation:
    cmd: >-
      sh -c 'printf "%s\n" perforation_table1 perforation_online perforation_svm_contact_depth perforation_force_ratio perforation_oracle_fp perforation_oracle_stiffness |
      xargs -P 2 -I{} python train.py experiment={} size=${size} trainer.enable_progress_bar=false ${train_overrides}'
    deps:
      - core
      - data/perforation_${size}.h5
      - train.py
      - datasets
      - models
      - pipelines
      - conf/train.yaml
      - conf/dataset
      - conf/datamodule
      - conf/model
      - conf/protocol
      - conf/trainer
      - conf/callbacks
      - conf/experiment/base
      - conf/experiment/perforation_table1.yaml
      - conf/experiment/perforation_svm_contact_depth.yaml
      - conf/experiment/perforation_online.yaml
      - conf/experiment/perforation_force_ratio.yaml
      - conf/experiment/perforation_oracle_fp.yaml
      - conf/experiment/perforation_oracle_stiffness.yaml
    params:
      - size
    outs:
      - checkpoints/perforation_table1
      - reports/perforation_table1
      - checkpoints/perforation_svm_contact_depth
      - reports/perforation_svm_contact_depth
      - checkpoints/perforation_online
      - reports/perforation_online
      - checkpoints/perforation_force_ratio
      - reports/perforation_force_ratio
      - checkpoints/perforation_oracle_fp
      - reports/perforation_oracle_fp
      - checkpoints/perforation_oracle_stiffness
      - reports/perforation_oracle_stiffness
      - reports/metrics/perforation_table1.json
      - reports/metrics/perforation_svm_contact_depth.json
      - reports/metrics/perforation_online.json
      - reports/metrics/perforation_force_ratio.json
      - reports/metrics/perforation_oracle_fp.json
      - reports/metrics/perforation_oracle_stiffness.json
    metrics:
      - reports/metrics/headline/perforation_table1.json
      - reports/metrics/headline/perforation_svm_contact_depth.json
      - reports/metrics/headline/perforation_online.json
      - reports/metrics/headline/perforation_force_ratio.json
      - reports/metrics/headline/perforation_oracle_fp.json
      - reports/metrics/headline/perforation_oracle_stiffness.json

  exploration:
    cmd: python evaluate.py dataset=perforation mode=exploration size=${size}
    deps:
      - core
      - checkpoints/perforation_online
      - checkpoints/perforation_force_ratio
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf/evaluate.yaml
      - conf/studies/perforation.yaml
      - conf/dataset/perforation.yaml
    outs:
      - reports/perforation_exploration
      - reports/metrics/perforation_exploration.json
    metrics:
      - reports/metrics/headline/perforation_exploration.json

  perforation_tables:
    cmd: python evaluate.py dataset=perforation mode=tables size=${size}
    deps:
      - core
      - reports/metrics/perforation_table1.json
      - reports/metrics/perforation_svm_contact_depth.json
      - reports/metrics/perforation_online.json
      - reports/metrics/perforation_force_ratio.json
      - reports/metrics/perforation_oracle_fp.json
      - reports/metrics/perforation_oracle_stiffness.json
      - reports/metrics/perforation_exploration.json
      - evaluate.py
      - pipelines/families/perforation
      - pipelines/metrics
      - pipelines/tables.py
      - pipelines/tracking
      - pipelines/plots.py
      - conf/evaluate.yaml
      - conf/dataset/perforation.yaml
    outs:
      - reports/perforation_tables

  simulate_palpation:
    cmd: python -m datasets.simulate dataset=palpation size=${size}
    deps:
      - core
      - datasets/simulate.py
      - datasets/plugins.py
      - datasets/seeding.py
      - datasets/store
      - datasets/palpation/tissue.py
      - datasets/palpation/scene.py
      - datasets/palpation/sensors.py
      - datasets/palpation/simulator.py
      - datasets/palpation/generate.py
      - datasets/palpation/schema.py
      - conf/dataset/palpation.yaml
    params:
      - size
    outs:
      - data/palpation_${size}.h5
      - data/palpation_${size}.manifest.csv

  # Table II (Tables III and IV, the ablation and the unseen-tissue study, are studies: studies/dvc.yaml)
  train_palpation:
    cmd: python train.py experiment=palpation_table2 size=${size} trainer.enable_progress_bar=false ${train_overrides}
    deps:
      - core
      - data/palpation_${size}.h5
      - train.py
      - datasets
      - models
      - pipelines
      - conf/train.yaml
      - conf/dataset
      - conf/datamodule
      - conf/model
      - conf/protocol
      - conf/trainer
      - conf/callbacks
      - conf/experiment/base
      - conf/experiment/palpation_table2.yaml
    params:
      - size
    outs:
      - checkpoints/palpation_table2
      - reports/palpation_table2
      - reports/metrics/palpation_table2.json
    metrics:
      - reports/metrics/headline/palpation_table2.json

  palpation_tables:
    cmd: python evaluate.py dataset=palpation mode=tables size=${size}
    deps:
      - core
      - reports/metrics/palpation_table2.json
      - evaluate.py
      - pipelines/families/palpation
      - datasets/palpation/scene.py
      - datasets/palpation/tissue.py
      - pipelines/statistics.py
      - pipelines/tables.py
      - pipelines/tracking
      - pipelines/plots.py
      - conf/evaluate.yaml
      - conf/dataset/palpation.yaml
    outs:
      - reports/palpation_tables

  simulate_suture:
    cmd: python -m datasets.simulate dataset=suture size=${size}
    deps:
      - core
      - datasets/simulate.py
      - datasets/plugins.py
      - datasets/seeding.py
      - datasets/store
      - datasets/suture/physics.py
      - datasets/suture/render.py
      - datasets/suture/simulator.py
      - datasets/suture/generate.py
      - datasets/suture/schema.py
      - conf/dataset/suture.yaml
    params:
      - size
    outs:
      - data/suture_${size}.h5
      - data/suture_${size}.manifest.csv

  # Tables 1-2's networks in two processes side by side (torch on one thread each): the encoder, the proposed network,
  # comparison network 1 and the baselines (suture_table1) beside comparison network 3 (suture_comparison3, the same folds)
  train_suture:
    cmd: >-
      sh -c 'printf "%s\n" suture_table1 suture_comparison3 |
      xargs -P 2 -I{} python train.py experiment={} size=${size} trainer.enable_progress_bar=false ${train_overrides}'
    deps:
      - core
      - data/suture_${size}.h5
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
      - conf/experiment/base
      - conf/experiment/suture_table1.yaml
      - conf/experiment/suture_comparison3.yaml
    params:
      - size
    outs:
      - checkpoints/suture_table1
      - reports/suture_table1
      - checkpoints/suture_comparison3
      - reports/suture_comparison3
      - reports/metrics/suture_table1.json
      - reports/metrics/suture_comparison3.json
    metrics:
      - reports/metrics/headline/suture_table1.json
      - reports/metrics/headline/suture_comparison3.json

  suture_tables:
    cmd: python evaluate.py dataset=suture mode=tables size=${size}
    deps:
      - core
      - reports/metrics/suture_table1.json
      - reports/metrics/suture_comparison3.json
      - evaluate.py
      - pipelines/families/suture
      - pipelines/statistics.py
      - pipelines/tables.py
      - pipelines/tracking
      - pipelines/plots.py
      - conf/evaluate.yaml
      - conf/dataset/suture.yaml
    outs:
      - reports/suture_tables

  simulate_endovascular:
    cmd: python -m datasets.simulate dataset=endovascular size=${size}
    deps:
      - core
      - datasets/simulate.py
      - datasets/plugins.py
      - datasets/seeding.py
      - datasets/parallel.py
      - datasets/store
      - datasets/endovascular/actions.py
      - datasets/endovascular/phantom.py
      - datasets/endovascular/mjcf.py
      - datasets/endovascular/physics.py
      - datasets/endovascular/render.py
      - datasets/endovascular/scenario.py
      - datasets/endovascular/planner.py
      - datasets/endovascular/simulator.py
      - datasets/endovascular/generate.py
      - datasets/endovascular/schema.py
      - conf/dataset/endovascular.yaml
    params:
      - size
    outs:
      - data/endovascular_${size}.h5
      - data/endovascular_${size}.manifest.csv

  train_endovascular:
    foreach:
      - endovascular_table1
    do:
      cmd: python train.py experiment=${item} size=${size} trainer.enable_progress_bar=false ${train_overrides}
      deps:
        - core
        - data/endovascular_${size}.h5
        - train.py
        - datasets
        - models
        - pipelines
        - conf/train.yaml
        - conf/dataset
        - conf/datamodule
        - conf/model
        - conf/protocol
        - conf/trainer
        - conf/callbacks
        - conf/experiment/base
        - conf/experiment/${item}.yaml
      params:
        - size
      outs:
        - checkpoints/${item}
        - reports/${item}
      metrics:
        - reports/metrics/${item}.json

  endovascular_dagger:
    cmd: python evaluate.py dataset=endovascular mode=dagger size=${size} progress=false
    deps:
      - core
      - data/endovascular_${size}.h5
      - checkpoints/endovascular_table1
      - reports/endovascular_table1
      - evaluate.py
      - train.py
      - datasets
      - models
      - pipelines
      - conf/evaluate.yaml
      - conf/train.yaml
      - conf/studies/endovascular.yaml
      - conf/dataset/endovascular.yaml
      - conf/datamodule
      - conf/model
      - conf/trainer
      - conf/callbacks
      - conf/experiment/base
      - conf/experiment/endovascular_table1.yaml
    params:
      - size
    outs:
      - checkpoints/endovascular_dagger:
          persist: true      # the rounds' work folder: a killed run resumes at its last finished round
      - reports/endovascular_dagger
      - reports/metrics/endovascular_dagger.json
    metrics:
      - reports/metrics/headline/endovascular_dagger.json

  endovascular_navigation:
    cmd: python evaluate.py dataset=endovascular mode=navigation size=${size} progress=false
    deps:
      - core
      - checkpoints/endovascular_table1
      - checkpoints/endovascular_dagger
      - evaluate.py
      - datasets
      - models
      - pipelines
      - conf/evaluate.yaml
      - conf/studies/endovascular.yaml
      - conf/dataset/endovascular.yaml
    params:
      - size
    outs:
      - reports/endovascular_navigation
      - reports/metrics/endovascular_navigation.json
    metrics:
      - reports/metrics/headline/endovascular_navigation.json

  endovascular_tables:
    cmd: python evaluate.py dataset=endovascular mode=tables size=${size}
    deps:
      - core
      - reports/metrics/endovascular_table1.json
      - reports/metrics/endovascular_navigation.json
      - reports/metrics/endovascular_dagger.json
      - evaluate.py
      - pipelines/families/endovascular
      - pipelines/tables.py
      - pipelines/tracking
      - pipelines/plots.py
      - conf/evaluate.yaml
      - conf/studies/endovascular.yaml
      - conf/dataset/endovascular.yaml
    outs:
      - reports/endovascular_tables

  # the results pages of the documentation site (mkdocs.yml), from the reports: no figure on them typed by hand;
  # one out per generated file (its md5 in dvc.lock), the pages and figures that docs/results.yaml names
  docs_results:
    cmd: python -m pipelines.docs_pages
    deps:
      - core/errors.py          # the files the generator imports (files, so tests/repo/test_docs_site.py checks each md5)
      - core/files.py
      - pipelines/docs_pages.py
      - docs/results.yaml
      - reports/endovascular_dagger
      - reports/endovascular_navigation
      - reports/endovascular_table1
      - reports/palpation_tables
      - reports/perforation_exploration
      - reports/perforation_tables
      - reports/scleral_replay
      - reports/scleral_tables
      - reports/suture_tables
    outs:
      - docs/results/index.md:
          cache: false
      - docs/results/scleral.md:
          cache: false
      - docs/results/perforation.md:
          cache: false
      - docs/results/palpation.md:
          cache: false
      - docs/results/suture.md:
          cache: false
      - docs/results/endovascular.md:
          cache: false
      - docs/results/img/scleral_tables-operating_curves.png:
          cache: false
      - docs/results/img/scleral_replay-alpha_by_condition.png:
          cache: false
      - docs/results/img/scleral_replay-replay_U1_C3.png:
          cache: false
      - docs/results/img/scleral_replay-fbg_calibration.png:
          cache: false
      - docs/results/img/perforation_tables-perforation_svm_contact_depth-confusion_all_folds.png:
          cache: false
      - docs/results/img/suture_tables-suture_table1-error_vs_view.png:
          cache: false
      - docs/results/img/endovascular_dagger-dagger_curve.png:
          cache: false
      - docs/results/img/endovascular_navigation-case3_operating_times.png:
          cache: false
      - docs/results/img/endovascular_navigation-fig9_trajectories.png:
          cache: false
      - docs/results/img/endovascular_navigation-fig10_force.png:
          cache: false
