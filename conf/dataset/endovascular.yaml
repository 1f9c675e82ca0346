# CNN guidewire navigation with force-mode servoing (papers/endovascular-cnn-navigation).
# Simulator: datasets/endovascular (MuJoCo 3.x cable guidewire in procedural planar phantoms).
name: endovascular
family: endovascular
run_name: ${dataset.name}_${model.name}
store: ${paths.data_dir}/endovascular_${size}.h5
simulate_if_missing: true
optimize_metric: val/action.balanced_accuracy.mean   # what train.py returns to a sweeper: the action network's balanced accuracy on the validation recordings
report_experiments: [endovascular_table1]             # the experiments evaluate.py mode=tables puts in its offline table

simulate:
  seed: 0
  styles: [steady, brisk, cautious, late, jittery]   # the five operators (datasets/endovascular/planner.py STYLES)
  frame_encoding: {kind: png}
  workers: 2               # simulation processes (the store is the same for any count: each demonstration has its own seed)

# The slave robot: action durations = max(0.6 mm / push_mm_s, 6 deg / rotate_deg_s) (datasets/endovascular/actions.py).
robot:
  push_mm_s: 2.4
  rotate_deg_s: 40.0

# Guidewire physics (datasets/endovascular/mjcf.py PhysicsConfig: every key and its unit). ``resolution`` picks a row
# of ``resolutions`` (measured on one loaded core, expert driving, events and 90 Hz sampling included,
# benchmarks/endovascular.py): default 12 + 4 capsules at 1/270 s (3 steps per force sample): 26-35x real time;
# coarse 8 + 3 at 1/180 s: about 60x (the expert succeeds about as often); fine 24 + 6 at 1/450 s: 4-6x.
# The chain uses coarse (the 6-minute CPU budget of simulate + train + the closed loop; measured on a loaded core with the
# expert driving three test phantoms: 40x real time, 5.3 ms per action vs 10.4 ms at default, the same 3 of 3 successes).
physics:
  resolution: coarse
  resolutions:
    coarse: {shaft_bodies: 8, tip_bodies: 3, steps_per_sample: 2}
    default: {shaft_bodies: 12, tip_bodies: 4, steps_per_sample: 3}
    fine: {shaft_bodies: 24, tip_bodies: 6, steps_per_sample: 5}
  sample_hz: 90.0
  wire_length_mm: 100.0
  wire_radius_mm: 0.45
  tip_length_mm: 7.2
  tip_angle_deg: 60.0
  wall_friction: 0.35
  channel_depth_mm: 4.0
  force_noise_n: 0.004
  target_radius_mm: 4.0
  # physics events that make the abnormal force mode (never a threshold on the operating force)
  block_window_s: 0.15
  block_ratio: 0.3
  buckle_tilt_deg: 35.0
  plaque_force_n: 0.05

# The camera and the paper's preprocessing (datasets/endovascular/render.py RenderConfig).
# view: tip = a tip-following region of interest, tip_view_mm square centred at the wire's tip (the view a C-arm operator
# collimates on the tip; the centre line drawn, the target's circle or a border marker towards it); full = the whole
# phantom, the paper's input. tip is a deviation from the paper made for the 64 px CPU network: in the whole-phantom
# image the J tip, whose orientation decides rotate vs push at a junction, spans a few pixels.
render:
  view: tip
  tip_view_mm: 24.0
  size: [64, 64]
  raw_scale: 4
  canny: [40, 110]
  blur_px: 1.2
  noise_sd: 6.0
  target_radius_mm: 4.0

# Sizes. demos_per_case: per case (or case group I / II / III), spread round-robin over the case's phantom kinds
# (I, III: medical; II: designed_1..3) and instances 0..instances-1, the five styles in turn.
# paper: the paper's counts (150 per case I, 200 per case II, 50 per case III by five operators).
sizes:
  smoke:
    {cases: ["I(a)", "II(a)", "II(c)", "III(b)"], kinds: [medical, designed_1], instances: 2, demos_per_case: {I: 2, II: 2, III: 2},
     time_limit_s: 12.0, max_actions: 45, frame_hw: [32, 32]}
  default:
    # 90 demonstrations (3x the 30 of before: 8 of 30 held an abnormal force event, so a fold's 3 validation demonstrations
    # rarely held one, and the force-mode CNN lost to the threshold, 0.70 vs 0.78 balanced accuracy; at 90: 17 hold one)
    {cases: ["I(a)", "I(b)", "II(a)", "II(b)", "II(c)", "III(a)", "III(b)"], instances: 3, demos_per_case: {I: 9, II: 18, III: 9},
     time_limit_s: 100.0, max_actions: 500, frame_hw: [64, 64]}
  paper:
    {cases: ["I(a)", "I(b)", "II(a)", "II(b)", "II(c)", "III(a)", "III(b)"], instances: 4, demos_per_case: {I: 150, II: 200, III: 50},
     time_limit_s: 100.0, max_actions: 800, frame_hw: [64, 64]}
torch_threads: 1                   # intra-op threads of torch in a fold (1: robust on 2 shared cores)
