# Root config of copacc.cli.train: train and evaluate a model under a protocol, tracked in MLflow.
# Its keys are typed by copacc.app_configs (schema_train): python -m copacc.cli.train --help lists them.
defaults:
  - schema_train
  - common/hydra
  - data: twin
  - build: default
  - model: hybrid
  - protocol: paper
  - _self_
  - debug: null            # small settings for a smoke run: debug=tiny (2 events per trip), debug=small (every model fits)
  - experiment: null       # conf/experiment/: overrides of the groups above
