# @package _global_
# evaluate.py settings of the scleral family: the closed-loop replay (Tables I-III) and checkpoint evaluation.
replay:
  users: [U1, U2, U3, U4, U5]
  reps: 5            # the paper repeats each condition 5 times per user
  seed: 100
  checkpoints:
    C2: ${paths.root}/checkpoints/scleral_lstm_h250/holdout/best.ckpt
    C3: ${paths.root}/checkpoints/scleral_lstm_h500/holdout/best.ckpt
  # C1m: an instantaneous |F| alarm at the level (from match_levels_mN) whose alarm rate on the training
  # user's recordings (match_users, open loop, no test user) is closest to the named predictor's
  matched: {C1m: C3}
  match_users: [U0]
  match_levels_mN: {start: 100.0, stop: 160.0, step: 0.5}   # the grid of candidate levels
  # What an alarm costs the simulated user (datasets/scleral/simulator.py AlarmResponse):
  response:
    pause_s: 0.3          # after backing off the user holds still this long before resuming: re-orienting after an
                          # auditory interruption takes a few hundred ms (task-resumption lag), so false alarms cost time too
    trust_prior: 3.0      # compliance = (3 + genuine) / (3 + judged) over recent alarms (probability matching, Bliss et al.
                          # 1995): a trained user heeds the first alarms, 2 false of 2 judged -> 60 %
    memory_s: 30.0        # alarms judged in the last 30 s (about one trial) set the compliance
    genuine_mN: 128.0     # an alarm is judged genuine when the perceived force exceeds 0.8 x the 160 mN unsafe level
                          # (visible port deformation) during the alarm or within judge_window_s after it
    judge_window_s: 1.0

checkpoint:
  path: ${paths.root}/checkpoints/scleral_lstm_h500/holdout/best.ckpt
  store: null        # default: the dataset's store
  users: [U1, U2, U3, U4, U5]
