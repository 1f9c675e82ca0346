# Parameters of `dvc repro` (the chain in dvc.yaml). The Hydra configs in conf/ hold the rest.
size: default          # simulator scale: smoke | default | paper
replay_reps: 5         # repetitions per user and condition in the closed-loop replay
replay_users: U1,U2,U3,U4,U5
train_overrides: ""    # extra Hydra overrides for every train stage, e.g. "trainer.max_epochs=3"
# The one experiment list of the chain: per family (dvc.yaml's train stage, a foreach over these keys), the
# train.py jobs, two at a time on the 2 cores (torch on one thread each; pipelines/train_jobs.py), the longest
# first so that neither core idles at the end. A job of several experiments (a,b,...) is one Hydra multirun:
# its runs pay Python's start-up once (a job's files and run are those of a single run, pipelines/job_key.py).
# An experiment is added here and in conf/experiment/; its family's tables list it in the dataset's
# report_experiments (tests/repo/test_experiment_lists.py checks the lists against each other).
train_jobs:
  scleral:
    - scleral_lstm_h500
    - scleral_lstm_h250
    - scleral_oracle_h500
    - scleral_rnn_h500
    # the estimator baselines: seconds of work each
    - scleral_kalman_h500,scleral_threshold_h500,scleral_threshold_tuned_h500,scleral_extrapolation_h500,scleral_threshold_tuned_h250,scleral_extrapolation_h250
  # Table I, the online detector, the contact-depth SVM, the force-ratio rule and its oracle ceilings (the GRU
  # comparison and the force-only ablation: studies/dvc.yaml perforation_models)
  perforation: [perforation_table1, perforation_online, perforation_svm_contact_depth, perforation_force_ratio,
                perforation_oracle_fp, perforation_oracle_stiffness]
  # Table II (Tables III and IV, the ablation and the unseen-tissue study: studies/dvc.yaml)
  palpation: [palpation_table2]
  # Tables 1-2: the encoder, the proposed network, comparison network 1 and the baselines (suture_table1)
  # beside comparison network 3 (suture_comparison3, the same folds)
  suture: [suture_table1, suture_comparison3]
  # the offline action and force accuracy (the closed loop: the endovascular_dagger / _navigation stages)
  endovascular: [endovascular_table1]
