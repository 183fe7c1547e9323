# @package _global_
# The smallest twin that runs end to end, for a smoke run of any command (and the app tests):
# 2 events per trip, Parquet logs only, one worker process, no progress bars. Too few events for
# the training protocols; debug=small trains every model. Usage: python -m copacc.cli.twin debug=tiny
twin:
  trips:
    trip1:
      n_events: 2
    trip2:
      n_events: 2
    trip3:
      n_events: 2
  logger:
    formats: [parquet]
n_jobs: 1
progress: false
