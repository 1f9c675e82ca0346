# @package _global_
# evaluate.py settings of the scleral family: the closed-loop replay (Tables I-III) and checkpoint evaluation.
replay:
  users: [U1, U2, U3, U4, U5]
  reps: 5            # the paper repeats each condition 5 times per user
  seed: 100
  checkpoints:
    C2: ${paths.root}/checkpoints/scleral/scleral_lstm_h250/holdout/best.ckpt
    C3: ${paths.root}/checkpoints/scleral/scleral_lstm_h500/holdout/best.ckpt
  # C1m: an instantaneous |F| alarm at the level (from match_levels_mN) whose alarm rate, open loop, is closest
  # to the named predictor's on the VALIDATION recordings of the predictor checkpoint's own fold (the fold's
  # "val" ids in <paths.root>/reports/scleral/<experiment>/folds.json, experiment and fold named by the checkpoint path
  # <paths.root>/checkpoints/scleral/<experiment>/<fold>/best.ckpt): trials the predictor was not trained on (its
  # training trials would flatter its alarm rate) and no test user's
  matched: {C1m: C3}
  match_folds_dir: ${tables.runs_dir}   # where <experiment>/folds.json lie (the training runs' report folders)
  match_levels_mN: {start: 100.0, stop: 160.0, step: 0.5}   # the grid of candidate levels
  # What an alarm costs the simulated user (datasets/scleral/simulator.py AlarmResponse):
  response:
    pause_s: 0.3          # after backing off the user holds still this long before resuming: re-orienting after an
                          # auditory interruption takes a few hundred ms (task-resumption lag), so false alarms cost time too
    trust_prior: 3.0      # compliance = (3 + genuine) / (3 + judged) over recent alarms (probability matching, Bliss et al.
                          # 1995): a trained user heeds the first alarms, 2 false of 2 judged -> 60 %
    memory_s: 30.0        # alarms judged in the last 30 s (about one trial) set the compliance
    # How the user judges an alarm genuine or false (AlarmJudge): by what they can see, one rule for every
    # warning source, independent of the level or model that raised the alarm. Genuine when the perceived force
    # (port deformation, seen after the perception latency) reaches the unsafe level during the alarm or within
    # judge_window_s after it, OR when within cue_window_s of hearing the onset the perceived force was rising
    # towards it (slope over slope_s, projected projection_s ahead, >= unsafe_mN). The perception latency
    # (0.35-0.55 s) exceeds the reaction time (0.25 s), so the cue window shows the force around the alarm before
    # the user's own back-off: a working early warning (force rising fast, then averted) is genuine; an alarm with
    # the force flat or falling and nothing unsafe after it is false, from a predictor far below the level or from
    # an instantaneous threshold near it alike. (The former rule, seen force > 128 mN, made every alarm of the
    # >= 128 mN matched threshold genuine by construction and a working early warning at lower force false.)
    unsafe_mN: ${dataset.label.threshold_mN}
    judge_window_s: 1.0
    cue_window_s: 0.4     # ~ the perception latency minus the reaction time plus the back-off's own lag
    slope_s: 0.2          # slope of the seen force over 0.2 s: tremor (8-12 Hz) and sensor noise average out
    projection_s: 0.5     # "would reach the unsafe level within half a second at this rate" = the longest horizon
    rearm_s: 0.1          # a warning rising again within 0.1 s (= dataset.events.merge_gap_ms) of stopping is the same
                          # alarm: a threshold chattering on sensor noise is heard as one alarm, one decision, one judgement

checkpoint:
  path: ${paths.root}/checkpoints/scleral/scleral_lstm_h500/holdout/best.ckpt
  store: null        # default: the dataset's store
  users: [U1, U2, U3, U4, U5]
