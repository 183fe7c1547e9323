# @package _global_
# Ablation: K = 3 clusters, no K selection.
defaults:
  - override /model/k_selection: fixed
model:
  k_selection:
    k: 3
experiment_name: ablation
