# The context-conditioned 1D-CNN residual decoder (copacc.zoo.cnn_decoder.Cnn1dDecoder)
_target_: copacc.zoo.cnn_decoder.Cnn1dDecoder
_convert_: all
embedding_dim: 8
hidden: 128
channels: [32, 16]
kernel_size: 5
lr: 0.002
weight_decay: 0.0001
max_epochs: 400
batch_size: 32
val_fraction: 0.2        # early stopping on this part of the *training* data
patience: 40
noise_std: 0.05          # augmentation (training part only): Gaussian noise, x the residuals' SD
warp_max: 0.1            # augmentation: temporal warping, max displacement as a fraction of L
n_augment: 3
loss: mse
random_state: ${seed}
n_threads: 1             # torch intra-op threads during fit/predict (1 is fastest for these tiny batches)
