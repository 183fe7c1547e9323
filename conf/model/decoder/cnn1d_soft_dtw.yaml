# The 1D-CNN residual decoder trained with the soft-DTW divergence (~1.5 s/epoch on 107 events: a shorter budget keeps a fit under ~40 s)
_target_: copacc.zoo.cnn_decoder.Cnn1dDecoder
_convert_: all
embedding_dim: 8
hidden: 128
channels: [32, 16]
kernel_size: 5
lr: 0.002
weight_decay: 0.0001
max_epochs: 25
batch_size: 32
val_fraction: 0.2        # early stopping on this part of the *training* data
patience: 8
noise_std: 0.05          # augmentation (training part only): Gaussian noise, x the residuals' SD
warp_max: 0.1            # augmentation: temporal warping, max displacement as a fraction of L
n_augment: 3
loss: soft_dtw
random_state: ${seed}
n_threads: 1             # torch intra-op threads during fit/predict (1 is fastest for these tiny batches)
