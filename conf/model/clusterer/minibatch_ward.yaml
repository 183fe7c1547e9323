# Ward for pooled fleets (10⁵-10⁶ profiles): mini-batch k-means to n_leaves leaves, then Ward on the leaves weighted by their counts
_target_: copacc.zoo.scalable_ward.MiniBatchWardClusterer
n_clusters: 3            # replaced by the K selector's choice at fit time
n_leaves: 1000           # N <= n_leaves profiles: plain Ward; memory of the leaf linkage 8 n_leaves² bytes
batch_size: 4096         # profiles per mini-batch k-means step (a few times n_leaves)
max_iter: 20             # at most this many k-means passes over the profiles (early stopping usually ends sooner)
random_state: ${seed}
