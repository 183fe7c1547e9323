# @package _global_
# Shape-aware decoder loss: the 1D-CNN trained with soft-DTW instead of MSE (does MSE training smooth peaks?).
defaults:
  - override /model/decoder: cnn1d_soft_dtw
experiment_name: decoder
