# Gradient-boosted trees (XGBoost, CPU) on the 11 context features; shallow, shrunk and subsampled for ~100 events
_target_: xgboost.XGBClassifier
n_estimators: 200
max_depth: 3
learning_rate: 0.05
subsample: 0.8
colsample_bytree: 0.8
min_child_weight: 1
reg_lambda: 1.0
tree_method: hist
n_jobs: 1
random_state: ${seed}
