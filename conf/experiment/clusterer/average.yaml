# @package _global_
# Clusterer swap: average instead of Ward (K still chosen by the paper's rule, on this clusterer's clusters).
defaults:
  - override /model/clusterer: average
experiment_name: clusterer
