# @package _global_
# Ablation: Gaussian-mixture clusters with K chosen by BIC.
defaults:
  - override /model/clusterer: gmm
  - override /model/k_selection: bic
experiment_name: ablation
