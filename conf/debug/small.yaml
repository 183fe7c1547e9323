# @package _global_
# A small twin that every model of the zoo fits in seconds to a minute (and the app tests' training
# runs): 10 forced-ACC, 60 manual and 50 shared-control events, Parquet logs only, one worker process,
# no progress bars. Usage: python -m copacc.cli.train debug=small (the numbers are not the paper's:
# use the default twin for those)
twin:
  trips:
    trip1:
      n_events: 10
    trip2:
      n_events: 60
    trip3:
      n_events: 50
  logger:
    formats: [parquet]
n_jobs: 1
progress: false
