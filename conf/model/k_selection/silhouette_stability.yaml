# The paper's rule: first K whose silhouette drop to K+1 is below the threshold (see copacc.zoo.k_selection)
_target_: copacc.zoo.k_selection.SilhouetteStability
k_min: 2
k_max: 8
threshold: 0.05
absolute: false
clusterer: null
sample_size: null        # null: the exact silhouette (O(N²)); n: scored on n events drawn once (fleets)
random_state: ${seed}    # seed of that draw
