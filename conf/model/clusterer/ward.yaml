# Agglomerative clustering with Ward linkage (minimum variance, Euclidean): the paper's clusterer
_target_: copacc.zoo.clustering.AgglomerativeClusterer
n_clusters: 3            # replaced by the K selector's choice at fit time
linkage: ward
