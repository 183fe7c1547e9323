# @package _global_
# Ablation: K chosen by the gap statistic instead of the silhouette-stability rule.
defaults:
  - override /model/k_selection: gap
experiment_name: ablation
