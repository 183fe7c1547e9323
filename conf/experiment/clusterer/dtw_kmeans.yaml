# @package _global_
# Clusterer swap: dtw_kmeans instead of Ward (K still chosen by the paper's rule, on this clusterer's clusters).
defaults:
  - override /model/clusterer: dtw_kmeans
experiment_name: clusterer
