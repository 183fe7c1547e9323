"""The paper's 1D-CNN residual decoder (torch).

CoP-ACC (Section III, "Context-Driven Classification and Residual Regression") refines the centroid
``a*_k`` of the selected cluster with a residual curve predicted from the 11-dimensional context
vector ``x_i`` and the cluster label ``y_i``; the personalised profile is ``a*_{y} + r_hat``. All
residual decoders share one signature (the contract, the centroid baseline and the torch-free
decoders are in :mod:`copacc.zoo.decoders`; the centroid decoder is re-exported here):

* ``fit(X (N, F), y (N, L), labels (N,) = None) -> self`` — ``y`` holds the residual curves R;
* ``predict(X (M, F), labels (M,) = None) -> (M, L)`` residuals (m/s^2).

:class:`Cnn1dDecoder`
    The paper's context-conditioned 1D-CNN decoder: a learned label embedding concatenated with the
    standardised context, fully connected layers, then stride-2 transposed 1-D convolutions up to an
    L-point residual. Trained with Adam on CPU, deterministically, with early stopping on a
    validation part of the training data and the paper's augmentations (Gaussian noise, temporal
    warping; :func:`~copacc.zoo.augment.augment_residuals`) applied to the training part
    only. Each epoch's validation loss goes to :func:`copacc.zoo.monitor.report` (Optuna pruning).
:func:`soft_dtw`, :func:`soft_dtw_divergence`
    The differentiable soft-DTW (Cuturi & Blondel 2017) behind ``Cnn1dDecoder(loss="soft_dtw")``;
    in :mod:`copacc.zoo.soft_dtw`.

**Which labels to train on.** Eq. (residual_curve) defines the residual with the event's own cluster
label, ``r_i = a_i - a*_{y_i}``, which implies training the decoder on the *true* labels ``y_i``,
while at inference it receives the classifier's ``y_hat`` (the overview of Section III also speaks of
conditioning "on the predicted cluster label"). The decoders use whatever labels they are given;
the pipeline chooses them (``HybridProfilePredictor(train_labels="true" | "predicted")``).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> X, labels = rng.normal(size=(20, 3)), np.arange(20) % 2
>>> R = 0.1 * X[:, :1] * np.sin(np.linspace(0, np.pi, 30))
>>> dec = Cnn1dDecoder(max_epochs=5, n_augment=1).fit(X, R, labels)
>>> dec.predict(X[:4], labels[:4]).shape, dec.n_epochs_
((4, 30), 5)
"""

from __future__ import annotations

import logging
import math
from numbers import Integral
from typing import Any, ClassVar

import numpy as np
import torch
from sklearn.preprocessing import StandardScaler
from torch import nn

from copacc.zoo.augment import augment_residuals  # looked up here at call time (tests spy on it)
from copacc.zoo.decoder_base import BaseResidualDecoder
from copacc.zoo.soft_dtw import SOFT_DTW_GAMMA, soft_dtw_divergence
from copacc.zoo.torch_loop import sgd_epoch, torch_fit_session, torch_threads, train_early_stopping

__all__ = ["Cnn1dDecoder"]

_log = logging.getLogger(__name__)

_LOSSES = ("mse", "soft_dtw")

# --------------------------------------------------------------------------------------------------
# 1D-CNN decoder
# --------------------------------------------------------------------------------------------------

def _deconv_padding(kernel_size: int) -> tuple[int, int]:
    """(padding, output_padding) making a stride-2 ConvTranspose1d exactly double the length.

    Output length of ConvTranspose1d: ``(l - 1) * 2 - 2 p + (k - 1) + op + 1``; it equals ``2 l`` for
    ``p = (k - 1) // 2`` and ``op = 2 + 2 p - k`` (1 for odd k, 0 for even k).
    """
    p = (kernel_size - 1) // 2
    return p, 2 + 2 * p - kernel_size


class _Cnn1dNet(nn.Module):
    """Embedding + context -> FC -> stride-2 transposed convolutions -> L-point residual.

    With E = embedding_dim, F = n_features, H = hidden, channels = (C0, ..., C_{S-1}) (S stages),
    L0 = ceil(L / 2**S) (S = 2 -> L0 = ceil(L / 4)):

    * label (B,) -> Embedding(K, E) -> (B, E); concat with standardised x (B, F) -> (B, E + F)
    * Linear(E + F, H) -> ReLU -> (B, H)
    * Linear(H, C0 * L0) -> reshape (B, C0, L0) -> ReLU
    * for s < S - 1: ConvTranspose1d(C_s, C_{s+1}, k, stride 2) -> ReLU: (B, C_{s+1}, L0 * 2**(s+1))
    * ConvTranspose1d(C_{S-1}, 1, k, stride 2) -> (B, 1, L0 * 2**S), no activation
    * crop to (B, L)

    Defaults (K = 3, E = 8, F = 11, H = 128, channels = (32, 16), k = 5, L = 100 -> L0 = 25):
    (B, 19) -> (B, 128) -> (B, 800) = (B, 32, 25) -> (B, 16, 50) -> (B, 1, 100) -> (B, 100).
    """

    def __init__(self, n_classes: int, n_features: int, L: int, embedding_dim: int, hidden: int,
                 channels: tuple[int, ...], kernel_size: int) -> None:
        super().__init__()
        self.L = L
        self.c0 = channels[0]
        self.L0 = math.ceil(L / 2 ** len(channels))
        self.embedding = nn.Embedding(n_classes, embedding_dim)
        self.fc = nn.Sequential(
            nn.Linear(embedding_dim + n_features, hidden),        # (B, E+F) -> (B, H)
            nn.ReLU(),
            nn.Linear(hidden, self.c0 * self.L0),                 # (B, H) -> (B, C0 * L0)
        )
        p, op = _deconv_padding(kernel_size)
        layers: list[nn.Module] = [nn.ReLU()]
        outs = list(channels[1:]) + [1]
        for s, (cin, cout) in enumerate(zip(channels, outs)):
            # (B, cin, l) -> (B, cout, 2 l)
            layers.append(nn.ConvTranspose1d(cin, cout, kernel_size, stride=2, padding=p, output_padding=op))
            if s < len(outs) - 1:
                layers.append(nn.ReLU())
        self.deconv = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor, label_idx: torch.Tensor) -> torch.Tensor:
        e = self.embedding(label_idx)                             # (B, E)
        h = self.fc(torch.cat([e, x], dim=1))                     # (B, C0 * L0)
        h = h.view(-1, self.c0, self.L0)                          # (B, C0, L0)
        out = self.deconv(h)                                      # (B, 1, L0 * 2**S)
        return out[:, 0, : self.L]                                # (B, L)


class Cnn1dDecoder(BaseResidualDecoder):
    """The paper's context-conditioned 1D-CNN residual decoder.

    The cluster label goes through a learned embedding, is concatenated with the standardised
    context, and is mapped by fully connected layers and stride-2 transposed 1-D convolutions to an
    L-point residual curve (layer shapes in :class:`_Cnn1dNet`; defaults with L = 100:
    ``(B, 8 + F) -> (B, 128) -> (B, 32, 25) -> (B, 16, 50) -> (B, 1, 100)``).

    ``fit(X, y, labels=None)`` / ``predict(X, labels=None)`` as every decoder
    (:class:`~copacc.zoo.decoders.BaseResidualDecoder`). Training, all on CPU and
    deterministic for a given ``random_state``:

    1. **Split.** If ``val_fraction > 0`` a validation part is drawn from the training data,
       stratified by label (``val_fraction * n_k`` rounded half up events of label k, at least one event
       per label kept for training, at least one validation event overall). Everything below is
       learnt from the training part only; the validation part serves early stopping only.
    2. **Scaling.** A :class:`~sklearn.preprocessing.StandardScaler` on the context; the residual
       targets are standardised too (per-point mean ``r_mean_``, one global scale ``r_scale_``),
       and predictions are mapped back to m/s^2.
    3. **Augmentation** (training part only, never the validation part, never :meth:`predict`):
       every epoch, ``n_augment`` fresh augmented copies of each training residual are drawn by
       :func:`augment_residuals` (temporal warp of at most ``warp_max * L`` samples, then Gaussian
       noise of std ``noise_std * std(training residuals)``) and trained on together with the
       originals (same context and label as their source event).
    4. **Optimisation.** Adam (``lr``, ``weight_decay``), mini-batches of ``batch_size`` shuffled by
       a seeded :class:`torch.Generator`; loss ``"mse"`` or ``"soft_dtw"`` (the soft-DTW
       divergence, gamma = 0.1, divided by L; :func:`soft_dtw_divergence`), both on standardised
       residuals.
    5. **Early stopping.** After each epoch the loss on the (un-augmented) validation part is
       computed; the weights with the lowest validation loss are kept, and training stops after
       ``patience`` epochs without improvement (or at ``max_epochs``). With ``val_fraction == 0``
       there is no early stopping: ``max_epochs`` epochs are trained and the last weights kept.
    6. **Monitoring.** After each epoch ``copacc.zoo.monitor.report(epoch, loss)`` is called with the
       validation loss (the training loss if there is no validation part), so an Optuna search
       can prune the trial (the pruning exception propagates; torch's global state is restored).

    Parameters
    ----------
    embedding_dim : int
        Size of the label embedding.
    hidden : int
        Width of the hidden fully connected layer.
    channels : tuple of int
        Channels entering each transposed convolution; ``len(channels)`` stride-2 stages, so the
        fully connected part outputs ``channels[0] x ceil(L / 2**len(channels))``.
    kernel_size : int
        Kernel of the transposed convolutions.
    lr, weight_decay : float
        Adam learning rate and L2 weight decay.
    max_epochs, batch_size, patience : int
        Epoch budget, mini-batch size, early-stopping patience (epochs).
    val_fraction : float
        Fraction of the training data held out for early stopping, in [0, 1).
    noise_std : float
        Std of the Gaussian target noise relative to the std of the training residuals.
    warp_max : float
        Maximal temporal-warp displacement as a fraction of L, in [0, 0.5).
    n_augment : int
        Augmented copies per training event and epoch (0: no augmentation).
    loss : {"mse", "soft_dtw"}
        Training and validation loss.
    random_state : int or None
        Seed of the split, the augmentation, the weight initialisation and the shuffling. ``None``
        draws a fresh seed (recorded in ``seed_``).
    n_threads : int
        torch intra-op threads during fit and predict (restored afterwards). 1 is fastest for these
        tiny batches; predictions can differ at ~1e-7 relative between thread counts.

    Attributes
    ----------
    module_ : torch.nn.Module
        The trained network (CPU, eval mode), with the best weights.
    scaler_ : StandardScaler
        Context scaler fitted on the training part.
    classes_ : ndarray of int
        Labels seen in :meth:`fit` (embedding row ``k`` is label ``classes_[k]``).
    n_classes_, n_features_in_, L_ : int
    r_mean_ : ndarray of shape (L_,)
        Per-point mean of the training residuals (m/s^2).
    r_scale_ : float
        Global std of the centred training residuals (m/s^2).
    train_index_, val_index_ : ndarray of int
        Rows of the fit data in the training and the validation part.
    n_epochs_ : int
        Epochs run.
    best_epoch_ : int
        Epoch (1-based) whose weights are kept.
    best_val_loss_ : float
        Lowest validation loss (standardised units; NaN without validation part).
    history_ : list of (float, float)
        ``(train_loss, val_loss)`` per epoch, standardised units (multiply an MSE by
        ``r_scale_ ** 2`` for (m/s^2)^2); the train loss is over originals and augmented copies.
    seed_ : int
        Seed actually used.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X, labels = rng.normal(size=(40, 3)), np.arange(40) % 3
    >>> R = 0.05 * X[:, :1] * np.sin(np.linspace(0, np.pi, 100))
    >>> dec = Cnn1dDecoder(max_epochs=20, random_state=0).fit(X, R, labels)
    >>> dec.predict(X[:5], labels[:5]).shape
    (5, 100)
    >>> len(dec.val_index_), len(dec.history_) == dec.n_epochs_
    (9, True)
    """

    _tags: ClassVar[dict[str, Any]] = {"iterative": True, "requires": "torch", "cost": "slow", "onnx": True}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"max_epochs": 2, "n_augment": 1, "random_state": 0}

    def __init__(self, embedding_dim: int = 8, hidden: int = 128, channels: tuple[int, ...] = (32, 16),
                 kernel_size: int = 5, lr: float = 2e-3, weight_decay: float = 1e-4, max_epochs: int = 400,
                 batch_size: int = 32, val_fraction: float = 0.2, patience: int = 40, noise_std: float = 0.05,
                 warp_max: float = 0.1, n_augment: int = 3, loss: str = "mse",
                 random_state: int | None = 0, n_threads: int = 1) -> None:
        self.embedding_dim = embedding_dim
        self.hidden = hidden
        self.channels = channels
        self.kernel_size = kernel_size
        self.lr = lr
        self.weight_decay = weight_decay
        self.max_epochs = max_epochs
        self.batch_size = batch_size
        self.val_fraction = val_fraction
        self.patience = patience
        self.noise_std = noise_std
        self.warp_max = warp_max
        self.n_augment = n_augment
        self.loss = loss
        self.random_state = random_state
        self.n_threads = n_threads

    # ---------------------------------------------------------------------------------------------
    def _check_params(self) -> None:
        def pos_int(name: str, v, minimum: int = 1) -> None:
            if not (isinstance(v, Integral) and not isinstance(v, bool) and v >= minimum):
                raise ValueError(f"{name} must be an integer >= {minimum}; got {v!r}")

        for name in ("embedding_dim", "hidden", "kernel_size", "max_epochs", "batch_size", "patience"):
            pos_int(name, getattr(self, name))
        pos_int("n_augment", self.n_augment, 0)
        channels = tuple(self.channels) if isinstance(self.channels, (tuple, list)) else ()
        if not channels or not all(isinstance(c, Integral) and c >= 1 for c in channels):
            raise ValueError(f"channels must be a non-empty tuple of positive integers; got {self.channels!r}")
        if not self.lr > 0:
            raise ValueError(f"lr must be > 0; got {self.lr}")
        if not self.weight_decay >= 0:
            raise ValueError(f"weight_decay must be >= 0; got {self.weight_decay}")
        if not 0 <= self.val_fraction < 1:
            raise ValueError(f"val_fraction must be in [0, 1); got {self.val_fraction}")
        if not self.noise_std >= 0:
            raise ValueError(f"noise_std must be >= 0; got {self.noise_std}")
        if not 0 <= self.warp_max < 0.5:
            raise ValueError(f"warp_max must be in [0, 0.5); got {self.warp_max}")
        if self.loss not in _LOSSES:
            raise ValueError(f"loss must be one of {_LOSSES}; got {self.loss!r}")
        if self.random_state is not None and not isinstance(self.random_state, Integral):
            raise ValueError(f"random_state must be an int or None; got {self.random_state!r}")

    def _split(self, lab: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Stratified (train, val) row indices; val empty if val_fraction == 0."""
        n = len(lab)
        if self.val_fraction == 0:
            return np.arange(n), np.empty(0, dtype=np.int64)
        val: list[np.ndarray] = []
        spare: list[int] = []
        for k in np.unique(lab):
            idx = rng.permutation(np.flatnonzero(lab == k))
            n_val = min(int(math.floor(self.val_fraction * len(idx) + 0.5)), len(idx) - 1)  # round half up
            val.append(idx[:n_val])
            if n_val == 0 and len(idx) >= 2:
                spare.append(int(idx[0]))
        val_idx = np.concatenate(val).astype(np.int64)
        if len(val_idx) == 0 and spare:                          # at least one validation event
            val_idx = np.array([spare[0]], dtype=np.int64)
        if len(val_idx) == 0:
            _log.warning("no validation event could be drawn (every label has a single event); "
                         "training %d epochs without early stopping", self.max_epochs)
        val_idx = np.sort(val_idx)
        train_idx = np.setdiff1d(np.arange(n), val_idx)
        return train_idx, val_idx

    def _loss_fn(self, pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Mean loss over the batch (standardised units); pred, target (B, L)."""
        if self.loss == "mse":
            return torch.mean((pred - target) ** 2)
        return torch.mean(soft_dtw_divergence(pred, target, SOFT_DTW_GAMMA)) / pred.shape[1]

    # ---------------------------------------------------------------------------------------------
    def _fit(self, X: np.ndarray, R: np.ndarray, lab: np.ndarray) -> None:
        """Train the decoder (split, scaling, augmentation, Adam, early stopping; see the class doc).

        Called by :meth:`~copacc.zoo.decoders.BaseResidualDecoder.fit` with validated
        contexts ``X`` (N, F), residuals ``R`` (N, L) and labels (N,).
        """
        channels = tuple(int(c) for c in self.channels)
        N, L = R.shape
        seed = (int(np.random.SeedSequence().generate_state(1)[0]) if self.random_state is None
                else int(self.random_state))
        rng = np.random.default_rng(seed)

        self.n_classes_ = len(self.classes_)
        self.seed_ = seed
        train_idx, val_idx = self._split(lab, rng)
        self.train_index_, self.val_index_ = train_idx, val_idx

        # everything learnt from the training part only
        self.scaler_ = StandardScaler().fit(X[train_idx])
        R_tr = R[train_idx]
        self.r_mean_ = R_tr.mean(axis=0)
        scale = float(np.std(R_tr - self.r_mean_))
        self.r_scale_ = scale if scale > 0 else 1.0
        noise_abs = self.noise_std * float(np.std(R_tr))         # m/s^2

        def to_t(Xa: np.ndarray, la: np.ndarray, Ra: np.ndarray | None = None):
            xt = torch.as_tensor(self.scaler_.transform(Xa), dtype=torch.float32)          # (n, F)
            lt = torch.as_tensor(np.searchsorted(self.classes_, la), dtype=torch.long)     # (n,)
            rt = None if Ra is None else torch.as_tensor((Ra - self.r_mean_) / self.r_scale_,
                                                         dtype=torch.float32)              # (n, L)
            return xt, lt, rt

        x_tr, l_tr, r_tr = to_t(X[train_idx], lab[train_idx], R_tr)
        has_val = len(val_idx) > 0
        if has_val:
            x_va, l_va, r_va = to_t(X[val_idx], lab[val_idx], R[val_idx])
        augmenting = self.n_augment > 0
        if augmenting:
            x_rep = x_tr.repeat(self.n_augment, 1)                # (n_aug * n_tr, F), copy-major
            l_rep = l_tr.repeat(self.n_augment)                   # (n_aug * n_tr,)

        def train_epoch(epoch: int) -> float:
            if augmenting:                                        # fresh copies every epoch
                R_aug = augment_residuals(R_tr, rng, noise_abs, self.warp_max, self.n_augment)
                r_aug = torch.as_tensor((R_aug - self.r_mean_) / self.r_scale_,
                                        dtype=torch.float32)                       # (n_aug * n_tr, L)
                xe, le, re = torch.cat([x_tr, x_rep]), torch.cat([l_tr, l_rep]), torch.cat([r_tr, r_aug])
            else:
                xe, le, re = x_tr, l_tr, r_tr
            return sgd_epoch(net, opt, gen, self.batch_size, (xe, le), re, self._loss_fn)

        with torch_fit_session(seed, self.n_threads) as gen:
            net = _Cnn1dNet(self.n_classes_, self.n_features_in_, L, self.embedding_dim, self.hidden,
                            channels, self.kernel_size)
            opt = torch.optim.Adam(net.parameters(), lr=self.lr, weight_decay=self.weight_decay)
            res = train_early_stopping(net, train_epoch,
                                       (lambda: self._loss_fn(net(x_va, l_va), r_va)) if has_val else None,
                                       self.max_epochs, self.patience)

        net.eval()
        self.module_ = net
        self.n_epochs_ = res.n_epochs
        self.best_epoch_ = res.best_epoch
        self.best_val_loss_ = res.best_val
        self.history_ = res.history
        _log.debug("Cnn1dDecoder: %d train / %d val events, L = %d, %d epoch(s), best epoch %d, "
                   "best val loss %.4g (%s, standardised)", len(train_idx), len(val_idx), L, self.n_epochs_,
                   self.best_epoch_, self.best_val_loss_, self.loss)

    def _predict(self, X: np.ndarray, lab: np.ndarray) -> np.ndarray:
        """Residual curves (M, L) in m/s^2 for validated ``X`` (M >= 1, F) and seen labels (M,);
        no augmentation, eval mode, no gradient."""
        xt = torch.as_tensor(self.scaler_.transform(X), dtype=torch.float32)            # (M, F)
        lt = torch.as_tensor(np.searchsorted(self.classes_, lab), dtype=torch.long)    # (M,)
        self.module_.eval()
        with torch_threads(getattr(self, "n_threads", 1)), torch.no_grad():
            out = self.module_(xt, lt).numpy().astype(np.float64)                      # (M, L)
        return out * self.r_scale_ + self.r_mean_
