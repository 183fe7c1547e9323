# @package _global_
# Hydra settings every command shares (each conf/<command>.yaml lists this after its schema).
# --help is written from the command's typed schema (copacc.app_configs.help_text); --cfg job prints the composed config.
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
  hydra_logging:                  # Hydra's launcher lines (the joblib repr, each job's overrides): copacc prints one line per job
    loggers:
      hydra_plugins.hydra_joblib_launcher: {level: WARNING}
      hydra._internal.core_plugins.basic_launcher: {level: WARNING}
  help:
    template: |-
      ${copacc.help:${hydra.job.config_name}}

      --cfg job prints the composed config, --hydra-help Hydra's own options.
