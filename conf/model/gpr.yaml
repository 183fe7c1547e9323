# End-to-end Gaussian process regression (ARD RBF + white noise) on PCA scores of the profiles (copacc.zoo.probabilistic.GprProfile)
_target_: copacc.zoo.probabilistic.GprProfile
n_components: 8          # PCA components, one GP each; clipped to min(N, L)
n_restarts_optimizer: 0  # extra random restarts of the kernel-hyperparameter optimiser
random_state: ${seed}
