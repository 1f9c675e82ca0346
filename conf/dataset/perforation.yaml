# Perforation risk of a membrane from tip force (papers/perforation-risk-detector).
name: perforation
family: perforation
run_name: ${dataset.name}_${model.name}
optimize_metric: val/balanced_accuracy.mean   # what train.py returns to a sweeper, on the validation recordings
store: ${paths.data_dir}/perforation_${size}.h5
simulate_if_missing: true
# The sample rate comes from the store (each recording's rate_hz: 1000 Hz simulated, the file's own when
# imported); every *_s below and the model's window (model.window.history_s / stride_s) are converted with it.
# A number here only asserts it: a store recorded at another rate is refused, naming both (datasets/perforation/rates.py).
sample_rate_hz: null
# experiments evaluate.py mode=tables puts in its tables, in order
report_experiments: [perforation_table1, perforation_svm_contact_depth, perforation_online, perforation_force_ratio, perforation_oracle_stiffness, perforation_oracle_fp]   # the GRU and the force-only SVM: studies/dvc.yaml
# ceilings (privileged simulator state, not deployable): shown as 'oracle (not deployable)', never the best row or a baseline
oracle_experiments: [perforation_oracle_fp, perforation_oracle_stiffness]
# the trivial baseline every model's margin is measured against (paired over folds) in the comparison table
baseline_experiment: perforation_force_ratio
paper_level1_share: 0.0045   # level-1 share of all samples implied by the paper's Table I

simulate:
  seed: 0
  operator: O1
  film:                       # variation between films (datasets/perforation/physics.py FilmPopulation, rationale there)
    stiffness_log_sd: 0.25    # log-normal stiffness per unit thickness: roll-to-roll modulus and clamping pretension
    stiffness_log_mean: 0.0
    thickness_um_mean: 8.0    # the paper's 8 um PVC film
    thickness_sd_um: 1.0      # cling-film thickness tolerance about +-12 %; stiffness scales with thickness
    x_perforation_mean_mm: 6.0
    x_perforation_sd_mm: 0.6  # critical deflection at the tear (defects, tip position): 10 %
    # together: f_p varies by about 39 % (CV; 90 % of films 1.8-6.2 N) between films; the old 5 % / 0.15 mm gave 8 %

# Demonstrations (each: pushes - 1 exploratory pushes, then the perforating push); paper: 8 demonstrations.
# event_free: further simulated demonstrations that never perforate (pushes - 1 light presses, then a firm press
# to a felt 0.5-1.0 N or a seen 3-3.8 mm that stops before the tear; on the default films it peaks at 0.13-0.38 of
# the force its film would tear at, i.e. often at level 1 but not level 2 of that film). They carry no risk level,
# stay out of training and of the per-level metrics, and measure false alarms (Table I footnote, fold metrics).
# smoke has none: with 4 + 1 recordings a fold's single validation recording could be the event-free one.
sizes:
  smoke: {demonstrations: 4, pushes: 2, event_free: 0}
  default: {demonstrations: 40, pushes: 4, event_free: 8}   # 48 recordings: 40 perforating test demonstrations over the folds (12 gave 4 folds of 3)
  paper: {demonstrations: 8, pushes: 4, event_free: 0}      # the paper's 8 demonstrations, as it had them

label:
  alpha_1: 0.2     # level 1 from alpha_1 f_p
  alpha_2: 0.4     # level 2 from alpha_2 f_p

front_end:
  q_force: 1.0e-5        # N^2 / sample, Kalman process noise of f
  q_rate: 1.0e-6         # (N / sample)^2, process noise of f_dot
  r: 0.0036              # N^2, measurement noise (0.06 N SD of the strain gauges)
  k_bar: 1.0             # N/mm, impedance prior in B (used when fit_impedance is false)
  c_bar: 0.004           # N s/mm
  fit_impedance: true    # k_bar, c_bar by least squares on the training demonstrations' contact samples
  contact_force_N: 0.3
  lam: 0.9               # RLS forgetting factor (the paper)
  p0: 1.0                # RLS P0 = I
  rls_scale: [0.01, 0.1] # regressor scales dx (mm), dx_dot (mm/s) (used when fit_scale is false)
  fit_scale: true        # RMS of the training regressors
  # contact depth x_c = depth beyond the film's rest plane (feature x_c, ours: models that name it in model.features)
  rest_plane_mm: 0.0     # used when fit_rest_plane is false
  fit_rest_plane: true   # the depth-axis intercept of the training demonstrations' loading samples below contact_force_N
  trace_max: 1.0e4       # bound on trace(P) against wind-up while the instrument is still
  # RLS excitation gate on |u / rls_scale| (models/rls.py: conditional updating); 0 = the paper's plain RLS. Off: on the
  # default store the gate did not raise the correlation of k_hat with the film stiffness (contact samples of the
  # perforated films, smoothed features: -0.026 at 0, -0.027 at 0.1, 0.014 at 1.0, measured for the issue-21 note):
  # k_hat follows the local slope of the stiffening film, s (k1 + 3 k3 x^2), which the depth drives more than s
  rls_gate: 0.0
  velocity_cutoff_hz: 30

features:
  # smoother: train and evaluate on RTS-smoothed features (the paper's offline Table I);
  # filter: forward-filter features throughout, the ones the online detector computes
  train: smoother

# Recordings without a perforation (imported: perforated false) have no f_p and so no risk level: they stay out
# of training and of the per-level metrics, and measure false alarms (level 2 on a trace that never perforates).
false_alarms:
  merge_gap_s: 0.1   # level-2 runs closer than this (s) are one alarm (a prediction flickering at its threshold)

# in seconds, converted at the store's rate (4, 1 and 4 samples at 1 kHz); the former sample counts
# (train_step, eval_step, val_step) are refused, naming these keys
sampling:
  train_step_s: 0.004  # one training sample (or window end) every 4 ms: every 4th 1 kHz sample
  eval_step_s: 0.001   # every 1 kHz sample is evaluated, as in the paper's Table I (also on the fold loop's validation pass)
  val_step_s: 0.004    # validation samples seen while fitting (early stopping, the SVM grid): 1 kHz neighbours are nearly identical

loader:
  batch_size: 512
  eval_batch_size: 8192
  num_workers: 0
