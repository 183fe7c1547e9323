# @package _global_
# End-to-end baseline: knn (context -> full profile, no clusters).
defaults:
  - override /model: knn
experiment_name: baseline
