# @package _global_
# The deployed detector: the same SVM trained on forward-filter features (what the online detector
# computes), 4-fold over demonstrations; its fold0 model drives the exploration study.
defaults:
  - base/perforation
  - override /model: perforation/svm_rbf

name: perforation_online
dataset:
  features:
    train: filter
