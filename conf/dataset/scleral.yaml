# Scleral force early warning (papers/scleral-force-early-warning).
name: scleral
family: scleral
run_name: ${dataset.name}_${model.name}_h${dataset.label.horizon_ms}
optimize_metric: val/f1.mean   # what train.py returns to a sweeper, on the validation recordings (beta alone rewards an always-on warning)
# experiments evaluate.py mode=tables puts in its tables, in order
report_experiments: [scleral_oracle_h500, scleral_lstm_h500, scleral_threshold_tuned_h500, scleral_extrapolation_h500, scleral_kalman_h500, scleral_rnn_h500, scleral_threshold_h500, scleral_lstm_h250, scleral_threshold_tuned_h250, scleral_extrapolation_h250]
# models that are trivial baselines (rows the model comparison measures each model's margin against)
report_baselines: [threshold_tuned, extrapolation, kalman, threshold]
# ceilings (privileged simulator state, not deployable): shown as 'oracle (not deployable)', never the best row or a baseline;
# the footnote gives each one's headroom over the strongest baseline
oracle_experiments: [scleral_oracle_h500]
# simulator channels added to the model's input (datasets/scleral/datamodule.py PRIVILEGED_CHANNELS): only an oracle sets them
privileged_channels: []
store: ${paths.data_dir}/scleral_${size}.h5
simulate_if_missing: true
# The sample rate comes from the store (each recording's rate_hz: 200 Hz simulated, the log's own when
# imported); every *_ms below is converted with it. A number here only asserts it: a store recorded at
# another rate is refused, naming both (datasets/scleral/rates.py).
sample_rate_hz: null

simulate:
  seed: 0
  workers: 2               # simulation processes (the store is the same for any count: each trial has its own seed)
  train_user: U0
  test_users: [U1, U2, U3, U4, U5]
  # how misoperations arise (datasets/scleral/simulator.py Behaviour): "paper" = lapse hazard rising with
  # fatigue and speed + slow pivot creep towards peripheral targets; "memoryless" = the former
  # constant-hazard lapses only (the 2026-12-22 and earlier figures). Fields beside the preset override it,
  # e.g. dataset.simulate.behaviour.fatigue_per_min=0. A changed behaviour needs a fresh store (dvc repro).
  behaviour:
    preset: paper

# Trials per user; paper: 50 training trials by one user, five validation users.
sizes:
  smoke: {train_trials: 8, test_trials: 1}   # 8: 2 validation trials, one that crosses the unsafe level and one that does not
  default: {train_trials: 24, test_trials: 22}   # 22 x 5 test users: >= 200 unsafe events for intervals on beta (18 gave 176)
  paper: {train_trials: 50, test_trials: 20}

label:
  threshold_mN: 160
  fraction: 0.1        # dangerous when more than 10 % of (t, t + horizon] is above the threshold
  horizon_ms: 500      # 250 or 500 in the paper

window:
  history_ms: 500      # the paper's 500 ms history
  input_rate_hz: 40    # history sampled at the predictor rate (every 5th sample at 200 Hz, every 50th at 2 kHz)
  train_step_ms: 25    # one training window every 25 ms
  eval_rate_hz: 40     # the paper's predictor runs at 40 Hz

loader:
  batch_size: 500      # the paper's mini-batches of 500 sequences
  shuffle: false       # the paper keeps sequences in order
  num_workers: 0
  eval_batch_size: 4096

events:
  merge_gap_ms: 100    # unsafe runs closer than this are one event
  # ONE look-back for every predictor (C1, C2 250 ms, C3 500 ms, baselines): beta counts an event when a
  # warning sample lies in [onset - lookback, onset), so the beta of every row compares. 500 ms = the
  # longest horizon of the paper; false alarms are judged on the same interval.
  lookback_ms: 500
  # beta_react counts only warnings with lead >= the reaction time: the paper's users react to the
  # auditory warning after ~250 ms (datasets/scleral/simulator.py UserProfile.reaction_s), so a shorter
  # lead cannot avert the event.
  reaction_ms: 250

# Fair operating points (evaluate.py mode=tables): beta / beta_react / lead against false alarms per
# minute over the decision threshold of every predictor, and a table at one common false-alarm rate;
# each predictor's cut for that rate is chosen on the fold's validation recordings, the row reports test.
operating_point:
  false_alarms_per_min: 2.0   # about one false alarm per half-minute trial: the rate at which the paper's users still heeded the alarm
  n_cuts: 60                  # decision thresholds per curve (quantiles of the predictor's score)

calibration:
  k_one: [[0.1223, -0.2994], [-0.2960, 0.0518], [0.1736, 0.2475]]
  k_two: [[0.1171, -0.2955], [-0.2889, 0.0551], [0.1718, 0.2404]]
  delta_l_mm: 4.0
