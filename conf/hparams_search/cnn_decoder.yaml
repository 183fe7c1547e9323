# @package _global_
# Optuna search space: the 1D-CNN residual decoder of the CoP-ACC hybrid (copacc.cli.search).
#   python -m copacc.cli.search hparams_search=cnn_decoder [experiment=paper] [overrides]
# Every other override on the command line is the base of every trial. Only keys under
# `hparams_search` are set here, so composing this file into the training app changes nothing.
hparams_search:
  study_name: cnn_decoder
  metric: test/override/mse      # a key of the metrics fit_and_log returns
  direction: minimize
  n_trials: 40                   # finished (COMPLETE + PRUNED) trials wanted in the whole study
  storage: null                  # null: sqlite:///<mlruns store>/optuna.db; an RDB URL to share the study
  best_out: null                 # null: conf/experiment/best/<study_name>.yaml
  heartbeat_interval: 30         # s between a running trial's heartbeats
  grace_period: 120              # s without heartbeat after which a RUNNING trial is failed (dead worker)
  max_retry: 1                   # a dead worker's trial is re-queued with the same params this many times
  exclusive: false               # true: fail every RUNNING trial at start (only if no other worker uses the study)
  max_failures_in_a_row: 5       # stop this worker after so many failed trials in a row
  poll_interval: 5               # s between checks while waiting for other workers' last trials
  sampler:
    _target_: optuna.samplers.TPESampler
    seed: ${seed}                # mixed with the trial number for each trial
    n_startup_trials: 10
    constant_liar: true          # workers sharing the study avoid sampling near each other's running trials
  pruner:                        # steps are the decoder's epochs (validation loss)
    _target_: optuna.pruners.MedianPruner
    n_startup_trials: 5
    n_warmup_steps: 30
    interval_steps: 5
    n_min_trials: 3              # most trials early-stop before epoch 60: compare with at least 3 that got there
  params:                        # override key: {type: float|int|categorical, low, high, log, step, choices}
    model.decoder.hidden: {type: int, low: 32, high: 256, log: true}
    model.decoder.lr: {type: float, low: 3.0e-4, high: 1.0e-2, log: true}
    model.decoder.embedding_dim: {type: int, low: 2, high: 16, step: 2}
    model.decoder.channels: {type: categorical, choices: [[16, 8], [32, 16], [64, 32], [32, 32, 16]]}
    model.decoder.weight_decay: {type: float, low: 1.0e-6, high: 1.0e-2, log: true}
