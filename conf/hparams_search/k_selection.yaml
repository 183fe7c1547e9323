# @package _global_
# Optuna search space: the silhouette-stability rule choosing the number of clusters K (copacc.cli.search).
#   python -m copacc.cli.search hparams_search=k_selection [model/decoder=none]
# Needs model/k_selection=silhouette_stability (the default). Keys and their meaning: see cnn_decoder.yaml.
hparams_search:
  study_name: k_selection
  metric: test/override/mse
  direction: minimize
  n_trials: 20
  storage: null
  best_out: null
  heartbeat_interval: 30
  grace_period: 120
  max_retry: 1
  exclusive: false
  max_failures_in_a_row: 5
  poll_interval: 5
  sampler:
    _target_: optuna.samplers.TPESampler
    seed: ${seed}
    n_startup_trials: 8
    constant_liar: true
  pruner:                        # decoder losses of different K are not comparable: no pruning
    _target_: optuna.pruners.NopPruner
  params:
    model.k_selection.k_max: {type: int, low: 3, high: 10}
    model.k_selection.threshold: {type: float, low: 0.005, high: 0.2, log: true}
