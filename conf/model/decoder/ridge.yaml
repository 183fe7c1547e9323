# Ridge residual decoder on [standardised context, one-hot label] (copacc.zoo.basic_decoders.RidgeDecoder)
_target_: copacc.zoo.basic_decoders.RidgeDecoder
alpha: 1.0
