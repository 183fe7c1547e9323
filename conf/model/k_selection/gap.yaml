# The gap statistic (Tibshirani, Walther & Hastie 2001): dispersion against uniform reference data, 1-SE rule
_target_: copacc.zoo.k_selection.GapStatistic
k_min: 2
k_max: 8
n_references: 20        # reference data sets B
min_cluster_size: 5     # a K that leaves a smaller cluster is not eligible
clusterer: null         # null: the pipeline's clusterer
random_state: ${seed}   # seed of the reference draws
