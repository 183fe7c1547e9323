# @package _global_
# The twin's fleet: 100 drivers sampled around the default driver (twin.driver_spread), Parquet logs
# of the channels the EventSet build reads (copacc.data.build.build_channels) and no truth state files
# (22,300 events by default). For the fleet job, copacc.cli.fleet.
# The decoder is ridge: the job fits a personal hybrid at every size for every driver, and the CNN
# decoder is the slowest stage of the hybrid (docs/zoo.md, the speed table).
defaults:
  - override /model/decoder: ridge

twin:
  n_drivers: 100
  logger:
    formats: [parquet]
    write_truth_state: false
    channels: [speed, accel_long, accel_lat, yaw_rate, steering_angle, throttle, acc_state, acc_set_speed,
               target_distance, target_rel_speed, target_accel, speed_limit]
