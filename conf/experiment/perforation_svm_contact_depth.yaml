# @package _global_
# Table I's SVM with the contact depth beyond the film's rest plane (x_c, ours) beside the paper's six
# features. The force at a given deflection and the tear force both scale with the film's stiffness
# (datasets/perforation/physics.py), so f_hat with x_c says how close a film is to its tear force
# without knowing the stiffness: what the force-ratio rule (and the paper's features) cannot.
defaults:
  - base/perforation
  - override /model: perforation/svm_rbf

name: perforation_svm_contact_depth
model:
  features: [f_hat, df_hat, v, a, k_hat, c_hat, x_c]
