# @package _global_
# Classifier swap: hist_gradient_boosting instead of the random forest, on the 11 context features.
defaults:
  - override /model/classifier: hist_gradient_boosting
experiment_name: classifier
