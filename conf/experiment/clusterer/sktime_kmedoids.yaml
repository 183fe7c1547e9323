# @package _global_
# Clusterer swap: sktime_kmedoids instead of Ward (K still chosen by the paper's rule, on this clusterer's clusters).
defaults:
  - override /model/clusterer: sktime_kmedoids
experiment_name: clusterer
