# @package _global_
# Ablation of Table I: the same SVM on the force features only (f_hat, df_hat), without the
# kinematic (v, a) and impedance (k_hat, c_hat) features: what those features add over the force.
defaults:
  - base/perforation
  - override /model: perforation/svm_rbf

name: perforation_svm_force_only
model:
  features: [f_hat, df_hat]
