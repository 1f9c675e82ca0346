# @package _global_
# A ceiling of Table I's comparison ("oracle (not deployable)"): the force-ratio rule with the thresholds scaled by
# the f_p each test film's true stiffness predicts (log f_p on log stiffness, least squares over the training films),
# privileged simulator state from the store manifest; same folds, features and metric code as perforation_force_ratio.
defaults:
  - base/perforation
  - override /model: perforation/force_ratio

name: perforation_oracle_stiffness
model:
  name: force_ratio_oracle_stiffness
  rule:
    oracle: stiffness
