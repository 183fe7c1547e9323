# @package _global_
# Clusterer swap: kshape instead of Ward (K still chosen by the paper's rule, on this clusterer's clusters).
defaults:
  - override /model/clusterer: kshape
experiment_name: clusterer
