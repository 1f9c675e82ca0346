# Suture tensile force from monocular video and tool position (papers/suture-tensile-force).
name: suture
family: suture
run_name: ${dataset.name}_${model.name}
store: ${paths.data_dir}/suture_${size}.h5
simulate_if_missing: true
report_experiments: [suture_table1]
# experiments split into parts that train side by side (the same folds, other stages): the tables join each part's fold
# results to its host's, fold by fold (pipelines/tracking.py joined_fold_results)
report_joined: {suture_table1: [suture_comparison3]}
optimize_metric: val/rmse_proposed.mean   # what train.py returns to a sweeper: RMSE (N) on the validation sequences (lower is better)

simulate:
  seed: 0
  skins: [Skin1, Skin2]                   # 387.23 / 68.26 kPa
  conditions: [1, 2]                      # start / end of a stitch
  frame_encoding: {kind: jpeg, quality: 95}   # raw 320 x 240 x 60 Hz frames would take about 56 GB at paper size
  test_seed: null                         # null: the test sequences from `seed` too; a number: a fresh (blind) test set from it,
                                          # the training sequences unchanged (experiment=suture_table1_blind, its own store)

# the robot's rig: the tool position is normalised by its fixed travel (mm), never by the data
rig:
  origin_mm: [360.0, -120.0, 60.0]
  travel_mm: 120.0

# Sizes. paper: the paper's 288 training + 120 test sequences at 60 Hz, 240 x 320 frames.
# default (2 CPU cores): one application per training view and target, one test target per skin,
# condition and view (cycling 1 / 2 / 3 N): 72 training + 40 test sequences, 48 x 64 frames at 10 Hz
# (5-10 s each: 50-100 frames); T = 32 steps then span 3.2 s instead of the paper's 0.53 s.
sizes:
  smoke:
    {train_views: [75, 60, 45], train_targets: [1.0, 3.0], applications: 1, test_views: [90, 65, 55, 30], test_targets: [1.0, 2.0, 3.0],
     test_targets_per_cell: 1, frame_hw: [24, 32], rate_hz: 5.0}
  default:
    {train_views: [75, 60, 45], train_targets: [0.5, 1.0, 1.5, 2.0, 2.5, 3.0], applications: 1,
     test_views: [90, 85, 80, 70, 65, 55, 50, 40, 35, 30], test_targets: [1.0, 2.0, 3.0], test_targets_per_cell: 1, frame_hw: [48, 64], rate_hz: 10.0}
  paper:
    {train_views: [75, 60, 45], train_targets: [0.5, 1.0, 1.5, 2.0, 2.5, 3.0], applications: 4,
     test_views: [90, 85, 80, 70, 65, 55, 50, 40, 35, 30], test_targets: [1.0, 2.0, 3.0], test_targets_per_cell: 3, frame_hw: [240, 320], rate_hz: 60.0}

loader:
  batch_size: 10            # frames per batch of the image networks (the paper: 10)
  window_batch_size: 64     # windows per batch of the temporal networks
  frame_cache_mb: 1024      # frames are read from the store per batch; decoded ones are kept up to this many MiB
                            # (default size: every frame of a fold fits, decoded once; paper size: ~42 GB decoded, bounded here)
plots:
  trace_views: [85, 70, 55, 40]   # Fig. 6: one test sequence per view (skins and conditions in turn)
table_views: [90, 65, 55, 30]      # the columns of Table 2 (the paper's), beside all views
torch_threads: 1                   # intra-op threads of torch in a fold (1: robust on 2 shared cores; null: torch's default)
