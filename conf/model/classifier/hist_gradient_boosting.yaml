# scikit-learn's histogram gradient boosting on the 11 context features (uses OpenMP threads: set OMP_NUM_THREADS=1 on small machines)
_target_: sklearn.ensemble.HistGradientBoostingClassifier
learning_rate: 0.1
max_iter: 100
max_leaf_nodes: 15
min_samples_leaf: 20
l2_regularization: 1.0
early_stopping: false
class_weight: balanced
random_state: ${seed}
