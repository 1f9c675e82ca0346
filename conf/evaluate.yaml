# Root config of evaluate.py.
defaults:
  - paths: default
  - dataset: scleral
  - tracking: sqlite
  - _self_
  - experiment: null

mode: tables       # tables | replay | checkpoint
size: default
seed: 0
name: scleral_${mode}

tables:
  # parent runs (experiment names) in table order; null = every completed experiment
  experiments: [scleral_lstm_h500, scleral_lstm_h250, scleral_rnn_h500, scleral_kalman_h500, scleral_threshold_h500, scleral_kfold_lstm_h500]

replay:
  users: [U1, U2, U3, U4, U5]
  reps: 5            # the paper repeats each condition 5 times per user
  seed: 100
  checkpoints:
    C2: checkpoints/scleral_lstm_h250/holdout/best.ckpt
    C3: checkpoints/scleral_lstm_h500/holdout/best.ckpt
  horizons_ms: {C1: 0}   # C2 and C3 use the horizon stored in their checkpoint

checkpoint:
  path: checkpoints/scleral_lstm_h500/holdout/best.ckpt
  store: null        # default: the dataset's store
  users: [U1, U2, U3, U4, U5]

hydra:
  job:
    chdir: false
  run:
    dir: outputs/${name}/${now:%Y-%m-%d_%H-%M-%S}
