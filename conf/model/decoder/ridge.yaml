# Ridge residual decoder on [standardised context, one-hot label] (copacc.zoo.decoders.RidgeDecoder)
_target_: copacc.zoo.decoders.RidgeDecoder
alpha: 1.0
