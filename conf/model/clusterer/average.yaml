# Agglomerative clustering with average linkage (mean pairwise Euclidean distance between clusters)
_target_: copacc.zoo.clustering.AgglomerativeClusterer
n_clusters: 3            # replaced by the K selector's choice at fit time
linkage: average
