# @package _global_
# End-to-end baseline: mlp (context -> full profile, no clusters).
defaults:
  - override /model: mlp
experiment_name: baseline
