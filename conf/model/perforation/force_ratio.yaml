# The trivial baseline: levels from the estimated force f_hat against alpha_1 / alpha_2 times the mean
# force at perforation of the fold's training demonstrations (nothing tuned, nothing learnt but a mean).
name: force_ratio
family: perforation
window: {history_s: 0.001, stride_s: 0.001}   # one feature vector per sample at 1 kHz (only f_hat is used); seconds, at the store's rate
rule:
  _target_: models.perforation.force_ratio.ForceRatioRule
  alpha_1: ${dataset.label.alpha_1}
  alpha_2: ${dataset.label.alpha_2}
  oracle: null    # null: the deployable rule | f_p: each test film's own f_p | stiffness: the f_p its true stiffness predicts (ceilings, not deployable)
module:             # what the fold fits (a FoldEstimator): the rule above, f_p_ref from the fold's training demonstrations
  _target_: pipelines.families.perforation.adapter.ForceRatioFoldEstimator
  rule: ${model.rule}
