# Root config of copacc.cli.detect: find the overtakes in logs without an annotator.
# Its keys are typed by copacc.app_configs (schema_detect): python -m copacc.cli.detect --help lists them.
defaults:
  - schema_detect
  - common/hydra
  - data: twin
  - build: default
  - model: hybrid
  - protocol: paper
  - detector: lane
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny (2 events per trip), debug=small (every model fits)
  - experiment: null       # conf/experiment/: overrides of the groups above
