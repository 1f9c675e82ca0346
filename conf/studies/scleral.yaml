# @package _global_
# evaluate.py settings of the scleral family: the closed-loop replay (Tables I-III) and checkpoint evaluation.
replay:
  users: [U1, U2, U3, U4, U5]
  reps: 5            # the paper repeats each condition 5 times per user
  seed: 100
  checkpoints:
    C2: ${paths.root}/checkpoints/scleral_lstm_h250/holdout/best.ckpt
    C3: ${paths.root}/checkpoints/scleral_lstm_h500/holdout/best.ckpt
  horizons_ms: {C1: 0}   # C2 and C3 use the horizon stored in their checkpoint

checkpoint:
  path: ${paths.root}/checkpoints/scleral_lstm_h500/holdout/best.ckpt
  store: null        # default: the dataset's store
  users: [U1, U2, U3, U4, U5]
