# Root config of copacc.cli.predict: a tracked or exported model's profiles for new events.
# Its keys are typed by copacc.app_configs (schema_predict): python -m copacc.cli.predict --help lists them.
defaults:
  - schema_predict
  - common/hydra
  - data: twin
  - build: default
  - model: hybrid
  - protocol: paper
  - predict: default
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny (2 events per trip), debug=small (every model fits)
  - experiment: null       # conf/experiment/: overrides of the groups above
