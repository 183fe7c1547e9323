# Centroid only: the paper's baseline without the residual decoder (a zero residual)
_target_: copacc.zoo.decoders.CentroidDecoder
