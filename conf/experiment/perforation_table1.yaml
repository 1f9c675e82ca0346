# @package _global_
# The paper's Table I: SVM (RBF, class weights [1, 1.2, 2]) in 4-fold cross-validation over demonstrations.
defaults:
  - override /dataset: perforation
  - override /model: perforation/svm_rbf
  - override /protocol: kfold_demonstration

name: perforation_table1
