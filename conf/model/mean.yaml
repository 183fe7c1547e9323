# End-to-end null model: the mean training profile for every context (copacc.zoo.end_to_end.MeanProfile)
_target_: copacc.zoo.end_to_end.MeanProfile
