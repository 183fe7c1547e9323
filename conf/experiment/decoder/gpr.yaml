# @package _global_
# Residual decoder swap: a Gaussian process instead of the 1D-CNN.
defaults:
  - override /model/decoder: gpr
experiment_name: decoder
