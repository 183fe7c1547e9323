# Root config of copacc.cli.export: export a tracked training run's model to ONNX (copacc.run.export.export_run).
# Its own primary config: an export needs nothing but the run, which records its data and model.
# Its keys (run_id, format, name, out_dir, tolerance_mps2, tracking_uri, log) are typed by copacc.app_configs
# (schema_export): python -m copacc.cli.export --help lists them with their defaults.
defaults:
  - schema_export
  - _self_

hydra:
  job:
    chdir: false
  callbacks:
    tracking_uri:
      _target_: copacc.cli.callbacks.TrackingUriCallback
  run:
    dir: outputs/export/${now:%Y-%m-%d}/${now:%H-%M-%S}
  help:
    template: |-
      ${copacc.help:export}

      --cfg job prints the composed config, --hydra-help Hydra's own options.
