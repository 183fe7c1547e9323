# K with the highest (Euclidean) silhouette score over [k_min, k_max]
_target_: copacc.zoo.k_selection.BestSilhouette
k_min: 2
k_max: 8
clusterer: null          # null: the pipeline's clusterer (Ward outside a pipeline); the curve varies its n_clusters
sample_size: null        # null: the exact silhouette (O(N²)); n: scored on n events drawn once (fleets)
random_state: ${seed}    # seed of that draw
