# Root config of copacc.cli.closed_loop: the twin's overtakes driven again with the learnt reference.
# Its keys are typed by copacc.app_configs (schema_closed_loop): python -m copacc.cli.closed_loop --help lists them.
defaults:
  - schema_closed_loop
  - common/hydra
  - data: twin
  - build: default
  - model: hybrid
  - protocol: paper
  - closed_loop: default
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny (2 events per trip), debug=small (every model fits)
  - experiment: null       # conf/experiment/: overrides of the groups above
