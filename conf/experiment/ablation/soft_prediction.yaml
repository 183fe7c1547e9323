# @package _global_
# Ablation: the probability-weighted mixture over clusters instead of the classifier's single label.
model:
  prediction: soft
experiment_name: ablation
