# @package _global_
# Classifier swap: logistic_regression instead of the random forest, on the 11 context features.
defaults:
  - override /model/classifier: logistic_regression
experiment_name: classifier
