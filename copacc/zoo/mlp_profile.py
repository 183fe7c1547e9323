"""End-to-end MLP baseline: a torch multilayer perceptron from the context to the whole profile.

The neural-network member of the end-to-end baselines of :mod:`copacc.zoo.end_to_end` (the paper's
reference to ANN-based ACC personalisation, Nava 2019), kept in its own module because it is the only
one that imports torch. Training mirrors :class:`~copacc.zoo.cnn_decoder.Cnn1dDecoder`: CPU, Adam,
seeded and deterministic, a validation part of the training data for early stopping (best weights
kept), ``torch.set_num_threads(n_threads)`` during fit/predict and restored afterwards, and one
:func:`copacc.zoo.monitor.report` per epoch so an Optuna search can prune.

``predict_dist(X)`` (:class:`~copacc.zoo.distribution.ProfileDistribution`, one Gaussian per event)
is ``predict`` with a **homoscedastic** per-point spread: the RMS of the network's residuals on the
validation part the early stopping already holds out (``resid_std_``), the same for every context.
It is a residual spread, not a model of uncertainty (no ensemble, no Gaussian head: both would change
``predict`` or multiply the fit time); see :class:`MlpProfile`.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> X = rng.normal(size=(40, 3))
>>> A = X[:, :1] * np.sin(np.linspace(0, np.pi, 20))          # (40, 20)
>>> mlp = MlpProfile(hidden=(16,), max_epochs=5, random_state=0).fit(X, A)
>>> mlp.predict(X[:3]).shape, mlp.n_epochs_
((3, 20), 5)
>>> d = mlp.predict_dist(X[:3])
>>> d.C, mlp.resid_source_, bool(np.allclose(d.mean(), mlp.predict(X[:3])))
(1, 'validation', True)
"""

from __future__ import annotations

import logging
import math
from numbers import Integral
from typing import Any, ClassVar

import numpy as np
import torch
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted
from torch import nn

from copacc.zoo._params import check_int_param, check_random_state_param, check_real_param
from copacc.zoo.base import BaseProfilePredictor
from copacc.zoo.distribution import PredictiveDistributionMixin, ProfileDistribution, gaussian
from copacc.zoo.torch_loop import sgd_epoch, torch_fit_session, torch_threads, train_early_stopping

__all__ = ["MlpProfile", "MIN_VAL_EVENTS"]

_log = logging.getLogger(__name__)

MIN_VAL_EVENTS = 5
"""Fewest training events for which a validation part is split off (below: train on all)."""


def _mlp(n_in: int, hidden: tuple[int, ...], n_out: int) -> nn.Sequential:
    """Linear -> ReLU blocks of widths ``hidden``, then a linear output layer: (B, n_in) -> (B, n_out)."""
    layers: list[nn.Module] = []
    width = n_in
    for h in hidden:
        layers += [nn.Linear(width, h), nn.ReLU()]               # (B, width) -> (B, h)
        width = h
    layers.append(nn.Linear(width, n_out))                      # (B, width) -> (B, L)
    return nn.Sequential(*layers)


class MlpProfile(PredictiveDistributionMixin, BaseProfilePredictor):
    """A multilayer perceptron from the standardised context (F,) to the standardised profile (L,).

    **Target.** The network outputs all L points of the profile, standardised with a per-point mean
    and *one* global scale (``(a - a_mean) / a_scale``, as :class:`~copacc.zoo.cnn_decoder.Cnn1dDecoder`
    does for residuals) — not PCA scores. With a single scale, the MSE it minimises and the
    validation loss it stops on are the profile MSE in (m/s²)² up to a constant factor, i.e. the
    metric the models are compared with, and there is no basis size to tune; the output layer is a
    linear map from the last hidden layer, so the predictions are combinations of ``hidden[-1]``
    learnt curves.

    **Precision.** The network trains and predicts in float64: on these tiny networks it costs ~1.3x
    the float32 time, and a row's prediction then does not depend on which batch it is predicted in
    (float32 BLAS kernels differ by ~1e-7 between batch sizes).

    **Training** (CPU, deterministic for a given ``random_state``):

    1. If N >= 5 and ``val_fraction > 0``, ``round(val_fraction * N)`` events (at least one, at most
       N - 1) are drawn at random as the validation part; the scalers and the network learn from
       the rest only. Otherwise all events are trained on and training runs ``max_epochs`` epochs.
    2. Adam (``lr``, ``weight_decay``), MSE, shuffled mini-batches of ``batch_size`` (a seeded
       :class:`torch.Generator`).
    3. After each epoch the validation loss is computed and passed to
       :func:`copacc.zoo.monitor.report` (the training loss when there is no validation part); the
       weights with the lowest validation loss are kept and training stops after ``patience``
       epochs without improvement.

    **Predictive distribution** (``predict_dist``): ``N(predict(x), resid_std_²)`` per point, with
    ``resid_std_[l]`` the RMS over the validation events of ``a_l − â_l`` — out of sample for the
    weights, though the validation part also chose the epoch (early stopping), which makes it slightly
    optimistic. Without a validation part (N < 5 or ``val_fraction = 0``) it is the RMS of the
    *training* residuals (``resid_source_ = "train"``, logged as a warning): optimistic. It is
    homoscedastic: the same spread for every context, so it cannot say where the network is unsure.

    Parameters
    ----------
    hidden : tuple of int, default=(64, 64)
        Widths of the hidden layers (each >= 1; ``()`` gives a linear model).
    lr : float, default=1e-3
        Adam learning rate (> 0).
    weight_decay : float, default=1e-4
        Adam L2 weight decay (>= 0).
    max_epochs : int, default=500
        Most epochs (>= 1).
    batch_size : int, default=32
        Mini-batch size (>= 1).
    val_fraction : float, default=0.2
        Part of the training data held out for early stopping, in [0, 1) (0: none).
    patience : int, default=40
        Epochs without a better validation loss before stopping (>= 1).
    random_state : int or None, default=None
        Seed of the split, the initial weights and the batch order (None: a fresh seed, ``seed_``).
    n_threads : int, default=1
        torch intra-op threads during fit/predict (restored afterwards); 1 is fastest for these
        tiny batches (more threads were ~30x slower on a 2-core machine).

    Attributes
    ----------
    module_ : torch.nn.Sequential
        The trained network (best validation weights), in eval mode.
    scaler_ : StandardScaler
        Context standardisation (training part).
    a_mean_ : ndarray of shape (L,)
        Per-point mean of the training profiles (m/s²).
    a_scale_ : float
        Global standard deviation of the centred training profiles (m/s²).
    n_epochs_ : int
        Epochs trained.
    best_epoch_ : int
        Epoch whose weights were kept (1-based).
    best_val_loss_ : float
        Its validation loss (standardised MSE); NaN without a validation part.
    history_ : list of (float, float)
        (train loss, validation loss) per epoch.
    train_index_, val_index_ : ndarray of int
        Rows of the training data in each part.
    seed_ : int
        Seed used.
    resid_std_ : ndarray of shape (L,)
        Per-point residual spread of ``predict_dist`` (m/s²).
    resid_source_ : {"validation", "train"}
        Which events ``resid_std_`` comes from.

    Examples
    --------
    >>> import numpy as np
    >>> from copacc.zoo.monitor import monitoring
    >>> X, A = np.random.default_rng(1).normal(size=(20, 2)), np.zeros((20, 8))
    >>> seen = []
    >>> with monitoring(lambda epoch, loss: seen.append(epoch)):
    ...     m = MlpProfile(hidden=(8,), max_epochs=3, random_state=0).fit(X, A)
    >>> seen
    [1, 2, 3]
    """

    _tags: ClassVar[dict[str, Any]] = {"iterative": True, "requires": "torch", "cost": "slow", "onnx": True}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"max_epochs": 100, "random_state": 0}

    def __init__(self, hidden: tuple[int, ...] = (64, 64), lr: float = 1e-3, weight_decay: float = 1e-4,
                 max_epochs: int = 500, batch_size: int = 32, val_fraction: float = 0.2, patience: int = 40,
                 random_state: int | None = None, n_threads: int = 1) -> None:
        self.hidden = hidden
        self.lr = lr
        self.weight_decay = weight_decay
        self.max_epochs = max_epochs
        self.batch_size = batch_size
        self.val_fraction = val_fraction
        self.patience = patience
        self.random_state = random_state
        self.n_threads = n_threads

    # ---------------------------------------------------------------------------------------------
    def _check_params(self) -> tuple[int, ...]:
        if not isinstance(self.hidden, (tuple, list)) or not all(
                isinstance(h, Integral) and not isinstance(h, bool) and h >= 1 for h in self.hidden):
            raise ValueError(f"hidden = {self.hidden!r} is invalid: expected a tuple of integers >= 1")
        check_real_param("lr", self.lr, 0.0, low_open=True)
        check_real_param("weight_decay", self.weight_decay, 0.0)
        for name in ("max_epochs", "batch_size", "patience", "n_threads"):
            check_int_param(name, getattr(self, name), 1)
        check_real_param("val_fraction", self.val_fraction, 0.0, 1.0)
        check_random_state_param(self.random_state)
        return tuple(int(h) for h in self.hidden)

    def _split(self, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(train, val) row indices; val empty if N < MIN_VAL_EVENTS or val_fraction == 0."""
        if n < MIN_VAL_EVENTS or self.val_fraction == 0:
            return np.arange(n), np.empty(0, dtype=np.int64)
        n_val = min(max(int(math.floor(self.val_fraction * n + 0.5)), 1), n - 1)   # round half up
        perm = rng.permutation(n)
        return np.sort(perm[n_val:]), np.sort(perm[:n_val])

    # ---------------------------------------------------------------------------------------------
    def _fit(self, X: np.ndarray, A: np.ndarray) -> MlpProfile:
        hidden = self._check_params()
        N, L = A.shape
        seed = (int(np.random.SeedSequence().generate_state(1)[0]) if self.random_state is None
                else int(self.random_state))
        rng = np.random.default_rng(seed)
        self.seed_ = seed
        train_idx, val_idx = self._split(N, rng)
        self.train_index_, self.val_index_ = train_idx, val_idx
        has_val = len(val_idx) > 0

        # everything learnt from the training part only
        self.scaler_ = StandardScaler().fit(X[train_idx])
        self.a_mean_ = A[train_idx].mean(axis=0)                 # (L,)
        scale = float(np.std(A[train_idx] - self.a_mean_))
        self.a_scale_ = scale if scale > 0 else 1.0

        def to_t(rows: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
            xt = torch.as_tensor(self.scaler_.transform(X[rows]), dtype=torch.float64)               # (n, F)
            at = torch.as_tensor((A[rows] - self.a_mean_) / self.a_scale_, dtype=torch.float64)     # (n, L)
            return xt, at

        x_tr, a_tr = to_t(train_idx)
        if has_val:
            x_va, a_va = to_t(val_idx)

        mse = lambda pred, target: torch.mean((pred - target) ** 2)
        with torch_fit_session(seed, self.n_threads) as gen:
            net = _mlp(X.shape[1], hidden, L).double()
            opt = torch.optim.Adam(net.parameters(), lr=self.lr, weight_decay=self.weight_decay)
            res = train_early_stopping(
                net, lambda epoch: sgd_epoch(net, opt, gen, self.batch_size, (x_tr,), a_tr, mse),
                (lambda: mse(net(x_va), a_va)) if has_val else None, self.max_epochs, self.patience)

        net.eval()
        self.resid_source_ = "validation" if has_val else "train"
        xr, ar = (x_va, a_va) if has_val else (x_tr, a_tr)
        with torch_threads(self.n_threads), torch.no_grad():
            res_std = (ar - net(xr)).numpy() * self.a_scale_                      # (n, L) m/s²
        self.resid_std_ = np.maximum(np.sqrt(np.mean(res_std ** 2, axis=0)), 1e-9)  # (L,)
        if not has_val:
            _log.warning("MlpProfile: no validation part (N = %d, val_fraction = %g): predict_dist's spread "
                         "comes from the training residuals (optimistic)", N, self.val_fraction)
        self.module_ = net
        self.n_epochs_ = res.n_epochs
        self.best_epoch_ = res.best_epoch
        self.best_val_loss_ = res.best_val
        self.history_ = res.history
        _log.debug("MlpProfile: %d train / %d val events, L = %d, %d epoch(s), best epoch %d, "
                   "best val loss %.4g (standardised MSE)", len(train_idx), len(val_idx), L,
                   self.n_epochs_, self.best_epoch_, self.best_val_loss_)
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        xt = torch.as_tensor(self.scaler_.transform(X), dtype=torch.float64)    # (M, F)
        with torch_threads(getattr(self, "n_threads", 1)), torch.no_grad():
            out = self.module_(xt).numpy()                                      # (M, L)
        return out * self.a_scale_ + self.a_mean_

    def _predict_dist(self, X: np.ndarray) -> ProfileDistribution:
        check_is_fitted(self, "resid_std_")
        return gaussian(self._predict(X), self.resid_std_)       # (M, 1, L)
