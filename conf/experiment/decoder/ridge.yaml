# @package _global_
# Residual decoder swap: ridge instead of the 1D-CNN.
defaults:
  - override /model/decoder: ridge
experiment_name: decoder
