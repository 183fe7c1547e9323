# The fleet job (copacc.cli.fleet; copacc.run.fleet.run_fleet): personal, population and
# population-prior models for every driver, the learning curve and its break-even.
_target_: copacc.run.fleet.FleetConfig
_convert_: all
sizes: [5, 10, 20, 40]          # the learning curve's training sizes (the driver's first n training events); "all" is added
test_size: 0.3                  # share of each driver's training-mode events held out (stratified by mode)
min_train_events: 10            # drivers with fewer training events are skipped and listed (skipped_drivers)
population_folds: 5             # drivers split into folds; a driver's population model is fitted on the other folds
metric: test/override/mse       # the curve's and the break-even's metric
n_boot: 2000                    # bootstrap resamples over drivers of the intervals
level: 0.95
max_child_runs: 500             # one MLflow child run per driver up to this many drivers; above: the table only
max_drivers: null               # the first N drivers only (a quick look at a big fleet)
task_dir: null                  # task results, keyed by (driver, data fingerprint, config hash); null: <cache_dir>/fleet-tasks
experiment: fleet               # MLflow experiment of the fleet jobs
