# Euclidean k-means (k-means++ initialisation, best of n_init runs)
_target_: copacc.zoo.clustering.KMeansClusterer
n_clusters: 3            # replaced by the K selector's choice at fit time
n_init: 10
random_state: ${seed}
