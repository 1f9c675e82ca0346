# The trivial baseline: levels from the estimated force f_hat against alpha_1 / alpha_2 times the mean
# force at perforation of the fold's training demonstrations (nothing tuned, nothing learnt but a mean).
name: force_ratio
family: perforation
window: {history: 1, stride: 1}   # one feature vector per sample (only f_hat is used)
rule:
  _target_: models.perforation.force_ratio.ForceRatioRule
  alpha_1: ${dataset.label.alpha_1}
  alpha_2: ${dataset.label.alpha_2}
  oracle: null    # null: the deployable rule | f_p: each test film's own f_p | stiffness: the f_p its true stiffness predicts (ceilings, not deployable)
