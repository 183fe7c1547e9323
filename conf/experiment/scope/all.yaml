# @package _global_
# Cluster all events before the split (what the paper most likely did; leaks test profiles into K and the clusters).
protocol:
  cluster_scope: all
experiment_name: scope
