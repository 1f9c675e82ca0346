# Root config of evaluate.py.
defaults:
  - paths: default
  - dataset: scleral
  - tracking: sqlite
  - _self_
  - experiment: null

mode: tables       # scleral: tables | replay | checkpoint; perforation: tables | exploration
size: default
seed: 0
name: ${dataset.name}_${mode}
dataset:
  run_name: ${name}   # no model here: the dataset's run name (used by train.py) is this run's name

tables:
  # parent runs (experiment names) in table order; null = every completed experiment
  experiments: ${dataset.report_experiments}

replay:
  users: [U1, U2, U3, U4, U5]
  reps: 5            # the paper repeats each condition 5 times per user
  seed: 100
  checkpoints:
    C2: checkpoints/scleral_lstm_h250/holdout/best.ckpt
    C3: checkpoints/scleral_lstm_h500/holdout/best.ckpt
  horizons_ms: {C1: 0}   # C2 and C3 use the horizon stored in their checkpoint

# perforation: the simulated haptic exploration study (Table II)
exploration:
  checkpoint: checkpoints/perforation_online/fold0/best.joblib
  subjects: [S1, S2, S3, S4, S5]
  presses: 16        # presses per subject at most (alternating films A and B)
  image_delay_ms: 200
  latch_withdraw_mm: 1.0   # level 2 stops the advance until the operator withdraws this far; null: no latch
  seed: 200

checkpoint:
  path: checkpoints/scleral_lstm_h500/holdout/best.ckpt
  store: null        # default: the dataset's store
  users: [U1, U2, U3, U4, U5]

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${name}/${now:%Y-%m-%d_%H-%M-%S}
