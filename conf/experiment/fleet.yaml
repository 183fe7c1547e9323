# @package _global_
# The twin's fleet: 100 drivers sampled around the default driver (twin.driver_spread), Parquet logs
# only and no truth state files (22,300 events by default). For the fleet job, copacc.cli.fleet.
# The decoder is ridge: the job fits 1 + 2 x 5 models per driver (population folds, personal and
# prior at every size), and the CNN's 8-20 s per fit would make 100 drivers a day's work on 2 cores.
defaults:
  - override /model/decoder: ridge

twin:
  n_drivers: 100
  logger:
    formats: [parquet]
    write_truth_state: false
