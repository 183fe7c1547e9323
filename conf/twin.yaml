# Root config of copacc.cli.twin: simulate (or reuse) the twin's data set and summarise it.
# Its keys are typed by copacc.app_configs (schema_twin): python -m copacc.cli.twin --help lists them.
defaults:
  - schema_twin
  - common/hydra
  - data: twin
  - realism: default       # reference values of the realism report (report=true)
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny, debug=small
