# @package _global_
# The strongest hybrid the zoo composes: K by the gap statistic, a GPR residual decoder, soft prediction.
defaults:
  - override /model/k_selection: gap
  - override /model/decoder: gpr
model:
  prediction: soft
experiment_name: hybrid
