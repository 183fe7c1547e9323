# @package _global_
# Ablation: K with the highest silhouette instead of the paper's stability rule.
defaults:
  - override /model/k_selection: best_silhouette
experiment_name: ablation
