# @package _global_
# Ablation: the true test clusters instead of the classifier's (the classifier's ceiling).
protocol:
  test_labels: oracle
experiment_name: ablation
