# @package _global_
# Ablation: K = 2 clusters, no K selection.
defaults:
  - override /model/k_selection: fixed
model:
  k_selection:
    k: 2
experiment_name: ablation
