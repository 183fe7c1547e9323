# k-NN residual decoder: mean residual of the nearest same-label training events (copacc.zoo.decoders.KnnDecoder)
_target_: copacc.zoo.decoders.KnnDecoder
n_neighbors: 5
weights: distance
