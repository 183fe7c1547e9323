# @package _global_
# End-to-end baseline: mean (context -> full profile, no clusters).
defaults:
  - override /model: mean
experiment_name: baseline
