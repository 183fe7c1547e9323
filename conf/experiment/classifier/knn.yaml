# @package _global_
# Classifier swap: knn instead of the random forest, on the 11 context features.
defaults:
  - override /model/classifier: knn
experiment_name: classifier
