# Root config of copacc. The defaults list picks the data source (the digital twin by default).
defaults:
  - data: twin
  - build: default
  - model: hybrid
  - protocol: paper
  - detector: lane
  - realism: default       # reference values of the twin's realism report (report=true)
  - validate: default      # counterfactual validation (copacc.cli.validate)
  - closed_loop: default   # closed loop on the twin (copacc.cli.closed_loop)
  - predict: default
  - fleet: default         # the fleet job (copacc.cli.fleet)
  - engine: local          # where independent tasks run: a local Dask cluster, or engine.address=tcp://host:8786
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny (2 events per trip), debug=small (every model fits)
  - experiment: null
  - hparams_search: null   # an Optuna search space (copacc.cli.search); conf/hparams_search/

experiment_name: default   # MLflow experiment the training run goes to
tracking_uri: null         # a shared store (http://host:5000, postgresql://user@host/db); null: $MLFLOW_TRACKING_URI, else ./mlruns (SQLite)
sweep_id: ${copacc.sweep_id:}   # --multirun: the sweep's identity (one per sweep process; its jobs share it)

seed: 0            # root seed: same config + same seed -> byte-identical files and identical numbers
n_jobs: 2          # worker processes for the twin (results do not depend on it)
cache_dir: ${oc.env:COPACC_CACHE,data/cache}   # simulated data sets are cached here, keyed by (twin config, seed, code)
out_dir: null      # write the data set to this folder instead of the cache
force: false       # re-simulate even if the cache holds this data set
reuse: true        # train: return the FINISHED run with the same configuration, seed, data and code instead of training again
register: false    # train: also register the logged model in the Model Registry as copacc-<config label> (tags: data fingerprint, metrics)
progress: true
n_examples: 4      # example events in the figure (one per mode, where available)
report: false      # twin app: also print the realism report (logged ACC / human driving vs references)

# EventSet build from your own logs (copacc.cli.eventset); null = the twin data set above
logs: null         # folder with one log per trip: <trip>.parquet | .mf4 | .csv | .log (candump)
annotations: null  # CSV: trip, event, t0, t_end   (default: <logs>/../annotations.csv)
trips: null        # CSV: trip, trip_type[, driver] (optional)
channels: null     # channel map: a name in conf/data/channels/ or a YAML path (not needed for twin logs)
eventset_out: null # where to save the EventSet (default: <logs>/../eventset-<logs name>-<key of files, annotations, map, build>, reused while they stay the same; the twin's: in its data set folder)
eventset: null     # a prebuilt EventSet folder (eventset.json + .parquet, from copacc.cli.eventset): every app uses it as is, nothing is built

# overtake detection (copacc.cli.detect)
detect_out: null   # folder for the detected annotations and figures (default: in the twin data set folder)
detect_ignore: [annotations.csv, trips.csv, lane_changes.csv, detect_skipped.csv, "*.tmp", ".*"]   # files in the logs folder that are not logs (shell patterns on the name); files with another extension than .parquet/.mf4/.csv/.log are ignored anyway
n_figures: 3       # trips with a detection figure
downstream: false  # also train the paper pipeline on the detected annotations and compare

hydra:
  job:
    chdir: false
  sweep:                          # the sweep id in the folder: two sweeps started in one second never share it
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}-${sweep_id}
  callbacks:
    tracking_uri:                 # applies `tracking_uri` before the app (and every sweep job) runs
      _target_: copacc.cli.callbacks.TrackingUriCallback
    mlflow_sweep:                 # --multirun: one MLflow parent run per sweep, each job a child run
      _target_: copacc.cli.callbacks.MlflowSweepCallback
      apps: [train]
