# K with the lowest BIC of a likelihood clusterer over [k_min, k_max]
_target_: copacc.zoo.k_selection.BicSelection
k_min: 2
k_max: 8
clusterer: null          # null: the pipeline's clusterer if it has a BIC, else GaussianMixtureClusterer()
random_state: ${seed}    # seed of the clusterer's EM initialisations
