# @package _global_
# Classifier swap: xgboost instead of the random forest, on the 11 context features.
defaults:
  - override /model/classifier: xgboost
experiment_name: classifier
