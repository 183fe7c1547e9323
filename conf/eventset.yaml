# Root config of copacc.cli.eventset: build an EventSet (the twin's, or from logs=...) and summarise it.
# Its keys are typed by copacc.app_configs (schema_eventset): python -m copacc.cli.eventset --help lists them.
defaults:
  - schema_eventset
  - common/hydra
  - data: twin
  - build: default
  - realism: default       # the twin's summary: reference values of its realism report (report=true)
  - _self_
  - debug: null
