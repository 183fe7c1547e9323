# @package _global_
# Clusterer swap: gmm instead of Ward (K still chosen by the paper's rule, on this clusterer's clusters).
defaults:
  - override /model/clusterer: gmm
experiment_name: clusterer
