# @package _global_
# The paper's Table I: SVM (RBF, class weights [1, 1.2, 2]) in 4-fold cross-validation over demonstrations.
defaults:
  - base/perforation
  - override /model: perforation/svm_rbf

name: perforation_table1
