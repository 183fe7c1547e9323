# scikit-learn MLP residual decoder on [standardised context, one-hot label] (copacc.zoo.decoders.MlpDecoder)
_target_: copacc.zoo.decoders.MlpDecoder
_convert_: all
hidden_layer_sizes: [64]
alpha: 0.001
max_iter: 500
early_stopping: true
random_state: ${seed}
