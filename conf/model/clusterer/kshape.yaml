# k-Shape (tslearn): shape-based distance on z-normalised profiles — ignores amplitude, clusters shape/timing
_target_: copacc.zoo.ts_clustering.KShapeClusterer
n_clusters: 3            # replaced by the K selector's choice at fit time
max_iter: 50
n_init: 1
random_state: ${seed}
