# k-means under soft-DTW with soft-DTW barycentres (tslearn); ~4 s per fit on 107 x 100 profiles
_target_: copacc.zoo.ts_clustering.TslearnKMeansClusterer
n_clusters: 3            # replaced by the K selector's choice at fit time
metric: softdtw
max_iter: 10
n_init: 1
gamma: 0.01              # soft-min temperature, in summed squared (m/s²)² (0.1 split well-separated families)
sakoe_chiba_radius: 10   # 10 % of L = 100; unconstrained (null) soft-DTW is 2-4x slower
random_state: ${seed}
