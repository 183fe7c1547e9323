# @package _global_
# Cluster the training part only (leakage-free; the default).
protocol:
  cluster_scope: fold
experiment_name: scope
