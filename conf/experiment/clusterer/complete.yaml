# @package _global_
# Clusterer swap: complete instead of Ward (K still chosen by the paper's rule, on this clusterer's clusters).
defaults:
  - override /model/clusterer: complete
experiment_name: clusterer
