# @package _global_
# Residual decoder swap: mlp instead of the 1D-CNN.
defaults:
  - override /model/decoder: mlp
experiment_name: decoder
