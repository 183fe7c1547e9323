# Root config of copacc.cli.validate: counterfactual validation against the twin's truth.
# Its keys are typed by copacc.app_configs (schema_validate): python -m copacc.cli.validate --help lists them.
defaults:
  - schema_validate
  - common/hydra
  - data: twin
  - build: default
  - model: hybrid
  - protocol: paper
  - validate: default
  - closed_loop: default
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny (2 events per trip), debug=small (every model fits)
  - experiment: null       # conf/experiment/: overrides of the groups above
