# @package _global_
# Ablation: centroid only (no residual decoder).
defaults:
  - override /model/decoder: none
experiment_name: ablation
