# k-nearest-neighbour vote on the standardised context features (copacc.zoo.classifiers.ScaledKNeighborsClassifier)
_target_: copacc.zoo.classifiers.ScaledKNeighborsClassifier
n_neighbors: 5
weights: distance
