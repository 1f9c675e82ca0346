# @package _global_
# The paper's Table I: SVM (RBF, class weights [1, 1.2, 2]) in 4-fold cross-validation over demonstrations.
# Its baseline, on the same folds and metric code: perforation_force_ratio (the comparison table of
# evaluate.py mode=tables gives the SVM's paired margin over it).
defaults:
  - base/perforation
  - override /model: perforation/svm_rbf

name: perforation_table1
