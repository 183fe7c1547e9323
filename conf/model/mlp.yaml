# End-to-end torch MLP, standardised context -> standardised profile, early stopping (copacc.zoo.mlp_profile.MlpProfile)
_target_: copacc.zoo.mlp_profile.MlpProfile
_convert_: all
hidden: [64, 64]         # hidden-layer widths
lr: 0.001
weight_decay: 0.0001
max_epochs: 500
batch_size: 32
val_fraction: 0.2        # early stopping on this part of the *training* data
patience: 40
random_state: ${seed}
n_threads: 1             # torch intra-op threads during fit/predict (1 is fastest for these tiny batches)
