# @package _global_
# Ablation: K = 5 clusters, no K selection.
defaults:
  - override /model/k_selection: fixed
model:
  k_selection:
    k: 5
experiment_name: ablation
