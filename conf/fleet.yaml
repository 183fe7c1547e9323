# Root config of copacc.cli.fleet: a personal model per driver of a fleet, on a Dask engine.
# Its keys are typed by copacc.app_configs (schema_fleet): python -m copacc.cli.fleet --help lists them.
defaults:
  - schema_fleet
  - common/hydra
  - data: twin
  - build: default
  - model: hybrid
  - protocol: paper
  - fleet: default
  - engine: local          # a local Dask cluster, engine=serial, or engine.address=tcp://host:8786
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny (2 events per trip), debug=small (every model fits)
  - experiment: null       # conf/experiment/: overrides of the groups above
