# End-to-end k-nearest-neighbour regression on the standardised context (copacc.zoo.end_to_end.KnnProfile)
_target_: copacc.zoo.end_to_end.KnnProfile
n_neighbors: 5           # clipped to the number of training events
weights: distance        # distance | uniform
