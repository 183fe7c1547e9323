# @package _global_
# Clusterer swap: kmeans instead of Ward (K still chosen by the paper's rule, on this clusterer's clusters).
defaults:
  - override /model/clusterer: kmeans
experiment_name: clusterer
