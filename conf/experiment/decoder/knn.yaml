# @package _global_
# Residual decoder swap: knn instead of the 1D-CNN.
defaults:
  - override /model/decoder: knn
experiment_name: decoder
