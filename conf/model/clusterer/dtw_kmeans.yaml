# k-means under dynamic time warping with DBA barycentres (tslearn); ~2 s per fit on 107 x 100 profiles
_target_: copacc.zoo.ts_clustering.TslearnKMeansClusterer
n_clusters: 3            # replaced by the K selector's choice at fit time
metric: dtw
max_iter: 10
n_init: 1
gamma: 0.01              # unused with metric dtw
sakoe_chiba_radius: 10   # 10 % of L = 100: a sample is matched at most 10 samples away
random_state: ${seed}
