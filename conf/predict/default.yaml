# Predict a new drive with a logged model (copacc.cli.predict; copacc.run.predict.PredictConfig)
_target_: copacc.run.predict.PredictConfig
_convert_: all
model: null          # MLflow model URI (models:/<name>@<alias>, models:/<name>/<version>, models:/<model id>, runs:/<run id>/model) or a model folder; model=<uri> on the command line sets it
out: null            # folder for predictions.parquet, metrics.json and the figure (null: the Hydra run folder, outputs/<date>/<time>)
model_sha256: null   # a model folder's digest (its logged-model tag copacc.artifact_sha256): the store records hashes for its URIs only
verify: true         # check the model's files against the hashes recorded when it was logged (false: only for a model you trust)
track: true          # log the prediction as an MLflow run ...
experiment: predict  # ... in this experiment
