# @package _global_
# Ablation: K = 4 clusters, no K selection.
defaults:
  - override /model/k_selection: fixed
model:
  k_selection:
    k: 4
experiment_name: ablation
