# End-to-end multi-output ridge regression on the standardised context (copacc.zoo.end_to_end.RidgeProfile)
_target_: copacc.zoo.end_to_end.RidgeProfile
alpha: 1.0               # L2 penalty on the standardised features (0 = least squares)
