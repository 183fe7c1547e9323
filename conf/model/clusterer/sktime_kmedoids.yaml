# sktime's TimeSeriesKMedoids under DTW, through the SktimeClusterer adapter (any sktime clusterer with n_clusters)
_target_: copacc.zoo.ts_clustering.SktimeClusterer
clusterer:
  _target_: sktime.clustering.k_medoids.TimeSeriesKMedoids
  metric: dtw
  n_init: 5
  max_iter: 50
n_clusters: 3            # replaced by the K selector's choice at fit time (set on the sktime clusterer)
random_state: ${seed}     # set on the sktime clusterer
