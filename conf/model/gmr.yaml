# End-to-end Gaussian mixture regression, E[profile | context] of a joint GMM (Lefevre 2016) (copacc.zoo.probabilistic.GmrProfile)
_target_: copacc.zoo.probabilistic.GmrProfile
n_components: 3          # mixture components (local linear regimes); clipped to N
n_pca: 5                 # PCA scores that represent a profile; clipped to min(N, L)
covariance_type: full    # full | tied | diag | spherical
reg_covar: 1.0e-06       # added to the covariance diagonals (standardised units)
random_state: ${seed}
