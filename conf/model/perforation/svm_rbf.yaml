# The paper's C-SVM with an RBF kernel and class weights [1, 1.2, 2] (scikit-learn SVC).
name: svm_rbf
family: perforation
C: 10.0
gamma: scale        # a float, or 'scale' (1 / (n_features * var)) on standardised features
class_weight: [1.0, 1.2, 2.0]
cache_size_mb: 500
max_iter: -1
window: {history_s: 0.001, stride_s: 0.001}   # one feature vector per sample at 1 kHz; seconds, at the store's rate
# null: the paper's C / gamma above. A grid, e.g. {C: [1, 10, 100], gamma: [scale, 0.5]}, is searched on the fold's
# validation demonstrations (balanced accuracy), never on its test demonstrations.
grid: null
# null: the paper's six front-end features (f_hat, df_hat, v, a, k_hat, c_hat); a list of names from those and x_c
# (contact depth beyond the rest plane, ours) for an ablation or an extension (datasets/perforation/frontend.py)
features: null
estimator:
  _target_: models.perforation.risk_svm.RiskSVM
  _convert_: all
  C: ${model.C}
  gamma: ${model.gamma}
  class_weight: ${model.class_weight}
  cache_size_mb: ${model.cache_size_mb}
  max_iter: ${model.max_iter}
module:             # what the fold fits (a FoldEstimator): the SVM above, with the validation grid and the feature subset
  _target_: pipelines.families.perforation.adapter.SVMFoldEstimator
  _convert_: all
  svm: ${model.estimator}
  grid: ${model.grid}
  features: ${model.features}
