# Export a tracked training run's model to ONNX (copacc.cli.export; copacc.run.export.export_run).
# Its own primary config: an export needs nothing but the run, which records its data and model.
run_id: null            # the training run (required): python -m copacc.cli.export run_id=<id>
format: onnx            # the only format
name: null              # the folder under out_dir (default: <config label>-<run id[:8]>)
out_dir: models         # the project's zoo of exported models (git-ignored)
tolerance_mps2: 1.0e-4  # largest |exported - Python| allowed over every event of the run's EventSet
tracking_uri: null      # the store the run is in (null: $MLFLOW_TRACKING_URI, else ./mlruns)
log: true               # also log the graph to the run (MLflow onnx model "onnx_model") and the card (export/)

hydra:
  job:
    chdir: false
  callbacks:
    tracking_uri:
      _target_: copacc.cli.callbacks.TrackingUriCallback
  run:
    dir: outputs/export/${now:%Y-%m-%d}/${now:%H-%M-%S}
