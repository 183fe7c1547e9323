# Gaussian-process residual decoder on [context, one-hot label], one ARD-RBF GP per PCA component (copacc.zoo.gp_decoder.GprDecoder)
_target_: copacc.zoo.gp_decoder.GprDecoder
n_components: 8          # PCA components of the residual curves, one GP each
n_restarts_optimizer: 0  # extra random restarts of the kernel-hyperparameter optimiser
random_state: ${seed}
