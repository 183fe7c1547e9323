# @package _global_
# Ablation: the CNN decoder without the noise / temporal-warp augmentation.
model:
  decoder:
    n_augment: 0
experiment_name: ablation
