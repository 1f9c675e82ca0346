# Every family: train@<family> (its jobs in params.yaml's train_jobs, the one experiment list) after its simulation
# Scleral: simulate -> train@scleral -> replay (closed loop, Tables I-III) -> tables (from mlflow)
# Perforation: simulate_perforation -> train@perforation -> exploration (Table II) -> perforation_tables (Table I)
# Palpation: simulate_palpation -> train@palpation (Table II, features cached in data/feature_cache) -> palpation_tables
# Suture: simulate_suture -> train@suture (Tables 1 and 2, traces) -> suture_tables
# Endovascular: simulate_endovascular -> train@endovascular (offline accuracy) -> endovascular_dagger (BC + DAgger rounds) -> endovascular_navigation (closed loop: Table 1, case III) -> endovascular_tables
# Docs: docs_results writes the site's results pages (docs/results/, committed to git: cache false) from the report folders above
stages:
  # Every family's networks and trivial baselines: one stage a family (train@<family>) over its jobs in params.yaml's
  # train_jobs, the one experiment list (pipelines/train_jobs.py: two at a time on the 2 cores, the stage fails when
  # one of them does). A family's runs write below checkpoints/<family>/, reports/<family>/ and reports/metrics/
  # (conf/train.yaml's paths.run_dir), so the outs do not name the experiments. The 5-fold cross-validation over
  # scleral trials, the GRU, the palpation ablation and unseen-tissue studies: studies/dvc.yaml.
  train:
    foreach: ${train_jobs}
    do:
      cmd: >-
        python -m pipelines.train_jobs ${key} --jobs 2 --
        size=${size} trainer.enable_progress_bar=false ${train_overrides}
      deps:
        - core
        - data/${key}_${size}.h5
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
        - conf/experiment
      params:
        - size
        - train_overrides
        - train_jobs.${key}
      outs:
        - checkpoints/${key}
        - reports/${key}
        - reports/metrics/${key}
      metrics:
        - reports/metrics/headline/${key}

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

  replay:
    cmd: python evaluate.py mode=replay size=${size} replay.reps=${replay_reps} replay.users=[${replay_users}]
    deps:
      - core
      - checkpoints/scleral
      - reports/scleral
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
      - reports/metrics/scleral
      - reports/metrics/scleral_replay.json
      - reports/scleral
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

  exploration:
    cmd: python evaluate.py dataset=perforation mode=exploration size=${size}
    deps:
      - core
      - checkpoints/perforation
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
      - reports/metrics/perforation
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

  palpation_tables:
    cmd: python evaluate.py dataset=palpation mode=tables size=${size}
    deps:
      - core
      - reports/metrics/palpation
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

  suture_tables:
    cmd: python evaluate.py dataset=suture mode=tables size=${size}
    deps:
      - core
      - reports/metrics/suture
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

  endovascular_dagger:
    cmd: python evaluate.py dataset=endovascular mode=dagger size=${size} progress=false
    deps:
      - core
      - data/endovascular_${size}.h5
      - checkpoints/endovascular
      - reports/endovascular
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
      - checkpoints/endovascular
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
      - reports/metrics/endovascular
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
      - reports/endovascular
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
