# @package _global_
# End-to-end baseline: gpr (context -> full profile, no clusters).
defaults:
  - override /model: gpr
experiment_name: baseline
