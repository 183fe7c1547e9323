# @package _global_
# End-to-end baseline: gmr (context -> full profile, no clusters).
defaults:
  - override /model: gmr
experiment_name: baseline
