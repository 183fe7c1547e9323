# The CoP-ACC hybrid ProfilePredictor; each stage is a sub-slot (model/clusterer=..., model/decoder=...).
defaults:
  - clusterer: ward
  - k_selection: silhouette_stability
  - classifier: random_forest
  - decoder: cnn1d
  - _self_
_target_: copacc.zoo.pipeline.HybridProfilePredictor
train_labels: "true"     # the decoder learns from the true cluster labels (as the paper's r_i = a_i - a*_{y_i})
prediction: hard         # hard: centroid + residual of the classifier's label (the paper) | soft: probability-weighted mixture over clusters
