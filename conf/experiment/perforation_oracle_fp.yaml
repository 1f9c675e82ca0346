# @package _global_
# A ceiling of Table I's comparison ("oracle (not deployable)"): the force-ratio rule with the thresholds scaled by
# each test demonstration's own force at perforation f_p (an event-free film: its static force at its tear deflection),
# privileged simulator state from the store manifest; same folds, features and metric code as perforation_force_ratio.
defaults:
  - base/perforation
  - override /model: perforation/force_ratio

name: perforation_oracle_fp
model:
  name: force_ratio_oracle_fp
  rule:
    oracle: f_p
