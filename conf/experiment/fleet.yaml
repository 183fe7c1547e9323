# @package _global_
# The twin's fleet: 100 drivers sampled around the default driver (twin.driver_spread), Parquet logs
# only and no truth state files (22,300 events by default). For the fleet job, copacc.cli.fleet.
twin:
  n_drivers: 100
  logger:
    formats: [parquet]
    write_truth_state: false
