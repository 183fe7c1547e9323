# k-NN residual decoder: mean residual of the nearest same-label training events (copacc.zoo.basic_decoders.KnnDecoder)
_target_: copacc.zoo.basic_decoders.KnnDecoder
n_neighbors: 5
weights: distance
