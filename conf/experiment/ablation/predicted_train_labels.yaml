# @package _global_
# Ablation: the decoder learns from out-of-fold predicted labels instead of the true clusters.
model:
  train_labels: predicted
experiment_name: ablation
