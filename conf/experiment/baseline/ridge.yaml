# @package _global_
# End-to-end baseline: ridge (context -> full profile, no clusters).
defaults:
  - override /model: ridge
experiment_name: baseline
