# Root config of copacc.cli.search: an Optuna search over any key of the training config.
# Its keys are typed by copacc.app_configs (schema_search): python -m copacc.cli.search --help lists them.
defaults:
  - schema_search
  - common/hydra
  - data: twin
  - build: default
  - model: hybrid
  - protocol: paper
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny (2 events per trip), debug=small (every model fits)
  - experiment: null       # conf/experiment/: overrides of the groups above
  - hparams_search: null   # the search space (conf/hparams_search/): required
