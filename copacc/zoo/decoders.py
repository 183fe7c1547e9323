"""Residual decoders without torch: the shared contract, the centroid baseline and three light decoders.

CoP-ACC (Section III) refines the centroid ``a*_k`` of the selected cluster with a residual curve
``r_hat(x, y)`` predicted from the context vector ``x`` and the cluster label ``y``; the profile is
``a*_y + r_hat``. Every residual decoder is a scikit-learn multi-output regressor with the label as
an optional fit/predict argument:

* ``fit(X (N, F), y (N, L), labels (N,) = None) -> self`` — ``y`` holds the residual curves
  ``R`` (m/s^2); ``labels=None`` means a single cluster (all labels 0). A 1-D ``y`` is taken as
  L = 1, and :meth:`~BaseResidualDecoder.predict` then returns 1-D.
* ``predict(X (M, F), labels (M,) = None) -> (M, L)`` residuals (m/s^2). A label never seen in
  ``fit`` is a ``ValueError``.

:class:`BaseResidualDecoder` (:mod:`copacc.zoo.decoder_base`, re-exported here) owns both public methods (validation, ``n_features_in_``, ``L_``,
``classes_``); subclasses write ``_fit(X, R, labels)`` and ``_predict(X, labels)`` on validated
float arrays. This module does not import torch; the 1D-CNN lives in :mod:`copacc.zoo.cnn_decoder`, its
training-time augmentation in :mod:`copacc.zoo.augment` (:func:`augment_residuals`, re-exported here).

Decoders
--------
:class:`CentroidDecoder`
    The paper's centroid-only baseline: a zero residual.
:class:`RidgeDecoder`
    Ridge regression on [standardised x, one-hot label].
:class:`KnnDecoder`
    Mean residual of the nearest training events of the same label (standardised context space).
:class:`MlpDecoder`
    scikit-learn's ``MLPRegressor`` on [standardised x, one-hot label] to standardised residuals.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> X, labels = rng.normal(size=(20, 3)), np.arange(20) % 2
>>> R = 0.1 * X[:, :1] * np.sin(np.linspace(0, np.pi, 30))          # (20, 30) residuals
>>> [d.fit(X, R, labels).predict(X[:2], labels[:2]).shape for d in (CentroidDecoder(), RidgeDecoder())]
[(2, 30), (2, 30)]
>>> RidgeDecoder().fit(X, R[:, 0]).predict(X[:2]).shape             # 1-D target, one cluster
(2,)
"""

from __future__ import annotations

import logging
from numbers import Integral
from typing import Any, ClassVar

import numpy as np
from sklearn.linear_model import Ridge
from sklearn.neighbors import NearestNeighbors
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import StandardScaler

from copacc.zoo._params import check_int_param, check_real_param
from copacc.zoo.augment import augment_residuals
from copacc.zoo.decoder_base import MIN_TRAIN_EVENTS, BaseResidualDecoder, _one_hot, check_labels

__all__ = ["BaseResidualDecoder", "CentroidDecoder", "RidgeDecoder", "KnnDecoder", "MlpDecoder",
           "augment_residuals", "check_labels", "MIN_TRAIN_EVENTS"]

_log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------------
# decoders
# --------------------------------------------------------------------------------------------------

class CentroidDecoder(BaseResidualDecoder):
    """The "no decoder" baseline: the residual is zero, so the profile is the centroid itself.

    Examples
    --------
    >>> import numpy as np
    >>> X, lab, R = np.zeros((6, 2)), np.array([0, 1, 0, 1, 0, 1]), np.ones((6, 4))
    >>> CentroidDecoder().fit(X, R, lab).predict(X[:1], lab[:1])
    array([[0., 0., 0., 0.]])
    """

    _tags: ClassVar[dict[str, Any]] = {"onnx": True}      # copacc.export.onnx_export knows it

    def __init__(self) -> None:
        pass

    def _fit(self, X: np.ndarray, R: np.ndarray, labels: np.ndarray) -> None:
        pass

    def _predict(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:
        return np.zeros((len(X), self.L_))

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.regressor_tags.poor_score = True          # a constant (zero) prediction, by design
        return tags


class RidgeDecoder(BaseResidualDecoder):
    """Ridge regression from [standardised context, one-hot label] to the residual curve.

    One multi-output :class:`~sklearn.linear_model.Ridge` (with intercept) on the design
    ``[StandardScaler(X), onehot(label)]`` (N, F + K): the context acts linearly and identically in
    every cluster, the label shifts the residual curve by a per-cluster offset (shrunk like the
    other coefficients).

    Parameters
    ----------
    alpha : float
        L2 penalty, >= 0 (on standardised features and indicators; residuals in m/s^2).

    Attributes
    ----------
    scaler_ : StandardScaler
    ridge_ : Ridge
        Coefficients (L, F + K): the first F columns for the standardised context.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.arange(12.0).reshape(6, 2); lab = np.array([0, 1] * 3)
    >>> R = X[:, :1] * np.ones((1, 3)) + lab[:, None]                    # exactly linear
    >>> dec = RidgeDecoder(alpha=1e-9).fit(X, R, lab)
    >>> np.round(dec.predict([[20.0, 21.0]], [1]), 6)
    array([[21., 21., 21.]])
    """

    _tags: ClassVar[dict[str, Any]] = {"onnx": True}      # copacc.export.onnx_export knows it

    def __init__(self, alpha: float = 1.0) -> None:
        self.alpha = alpha

    def _check_params(self) -> None:
        check_real_param("alpha", self.alpha, 0.0)

    def _design(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:
        return np.hstack([self.scaler_.transform(X), _one_hot(labels, self.classes_)])  # (n, F + K)

    def _fit(self, X: np.ndarray, R: np.ndarray, labels: np.ndarray) -> None:
        self.scaler_ = StandardScaler().fit(X)
        self.ridge_ = Ridge(alpha=float(self.alpha)).fit(self._design(X, labels), R)

    def _predict(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:
        return self.ridge_.predict(self._design(X, labels)).reshape(len(X), self.L_)


_KNN_WEIGHTS = ("uniform", "distance")


class KnnDecoder(BaseResidualDecoder):
    """Mean residual of the nearest training events of the same label, in standardised context space.

    The context is standardised on the training data. For a query with label ``k`` the
    ``n_neighbors`` nearest training events *with label k* are found (Euclidean distance) and
    their residual curves averaged, uniformly or with weights ``1 / distance`` (``"distance"``: a
    training event at distance 0 — e.g. the query is a training input — takes all the weight,
    several at distance 0 share it equally).

    **Small labels.** If label ``k`` has fewer than ``n_neighbors`` training events, its queries
    use the ``n_neighbors`` nearest events among *all* training events instead (all labels; a
    warning is logged and the labels are listed in ``fallback_labels_``). Labels with at least
    ``n_neighbors`` members never mix with other labels.

    Parameters
    ----------
    n_neighbors : int
        Neighbours averaged, >= 1 and <= N.
    weights : {"uniform", "distance"}

    Attributes
    ----------
    scaler_ : StandardScaler
    fallback_labels_ : ndarray of int
        Labels whose queries use all training events.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[0.0], [1.0], [2.0], [3.0], [4.0], [5.0]]); lab = np.array([0, 0, 0, 1, 1, 1])
    >>> R = np.arange(6.0)[:, None] * np.ones((1, 2))
    >>> KnnDecoder(n_neighbors=1).fit(X, R, lab).predict([[2.9]], [0])   # nearest label-0 event: x = 2
    array([[2., 2.]])
    """

    def __init__(self, n_neighbors: int = 5, weights: str = "distance") -> None:
        self.n_neighbors = n_neighbors
        self.weights = weights

    def _check_params(self) -> None:
        check_int_param("n_neighbors", self.n_neighbors, 1)
        if self.weights not in _KNN_WEIGHTS:
            raise ValueError(f"weights must be one of {_KNN_WEIGHTS}; got {self.weights!r}")

    def _fit(self, X: np.ndarray, R: np.ndarray, labels: np.ndarray) -> None:
        k = int(self.n_neighbors)
        if k > len(X):
            raise ValueError(f"n_neighbors = {k} is larger than the number of training events ({len(X)})")
        self.scaler_ = StandardScaler().fit(X)
        Z = self.scaler_.transform(X)                                       # (N, F)
        self._fit_R = R                                                     # (N, L) training residuals
        everyone = np.arange(len(X))
        self._index: list[tuple[np.ndarray, NearestNeighbors]] = []         # per class: (rows, neighbours)
        fallback = []
        for c in self.classes_:
            rows = np.flatnonzero(labels == c)
            if len(rows) < k:
                fallback.append(int(c))
                rows = everyone
            self._index.append((rows, NearestNeighbors(n_neighbors=k).fit(Z[rows])))
        self.fallback_labels_ = np.asarray(fallback, dtype=np.int64)
        if fallback:
            _log.warning("KnnDecoder: label(s) %s have fewer than n_neighbors = %d training events; their "
                         "queries use the nearest events of all labels", fallback, k)

    def _predict(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:
        Z = self.scaler_.transform(X)                                       # (M, F)
        out = np.empty((len(X), self.L_))
        for c, (rows, nn) in zip(self.classes_, self._index):
            q = np.flatnonzero(labels == c)
            if len(q) == 0:
                continue
            dist, ind = nn.kneighbors(Z[q])                                 # (m, k) each
            if self.weights == "distance":
                zero = dist <= 0.0
                with np.errstate(divide="ignore"):
                    w = 1.0 / dist
                exact = zero.any(axis=1)
                w[exact] = zero[exact]                                      # exact matches take all weight
            else:
                w = np.ones_like(dist)
            w /= w.sum(axis=1, keepdims=True)
            out[q] = np.einsum("mk,mkl->ml", w, self._fit_R[rows[ind]])          # (m, L)
        return out


class MlpDecoder(BaseResidualDecoder):
    """scikit-learn's MLP from [standardised context, one-hot label] to the standardised residual curve.

    The context is standardised (``StandardScaler``); the targets are standardised like the CNN's:
    per-point mean ``r_mean_`` and one global scale ``r_scale_`` (so the squared loss weights the L
    points as the MSE in m/s^2 does); predictions are mapped back to m/s^2. Adam, ReLU, L2 penalty
    ``alpha``. Early stopping (``early_stopping=True``) holds out 10 % (rounded up) of the training
    events; it needs at least 2 of them, so below 11 training events it is switched off
    (``early_stopping_`` records what was used).

    Parameters
    ----------
    hidden_layer_sizes : tuple of int
        Widths of the hidden layers.
    alpha : float
        L2 penalty, >= 0.
    max_iter : int
        Epoch budget.
    early_stopping : bool
        Stop when the validation score stops improving (10 % of the training events; N >= 11).
    random_state : int or None
        Seed of the weight initialisation, the split and the shuffling.

    Attributes
    ----------
    scaler_ : StandardScaler
    mlp_ : MLPRegressor
    r_mean_ : ndarray of shape (L_,)
    r_scale_ : float
    n_iter_ : int
        Epochs run.
    early_stopping_ : bool

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X, lab = rng.normal(size=(30, 3)), np.arange(30) % 3
    >>> R = 0.1 * X[:, :1] * np.ones((1, 5))
    >>> MlpDecoder(max_iter=300, random_state=0).fit(X, R, lab).predict(X[:2], lab[:2]).shape
    (2, 5)
    """

    _tags: ClassVar[dict[str, Any]] = {"onnx": True}      # copacc.export.onnx_export knows it


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"max_iter": 50, "random_state": 0}

    def __init__(self, hidden_layer_sizes: tuple[int, ...] = (64,), alpha: float = 1e-3, max_iter: int = 500,
                 early_stopping: bool = True, random_state: int | None = None) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.alpha = alpha
        self.max_iter = max_iter
        self.early_stopping = early_stopping
        self.random_state = random_state

    def _check_params(self) -> None:
        sizes = self.hidden_layer_sizes
        if not (isinstance(sizes, (tuple, list)) and sizes
                and all(isinstance(s, Integral) and not isinstance(s, bool) and s >= 1 for s in sizes)):
            raise ValueError(f"hidden_layer_sizes must be a non-empty tuple of positive integers; got {sizes!r}")
        check_real_param("alpha", self.alpha, 0.0)
        check_int_param("max_iter", self.max_iter, 1)
        if not isinstance(self.early_stopping, (bool, np.bool_)):
            raise ValueError(f"early_stopping must be True or False; got {self.early_stopping!r}")
        if self.random_state is not None and not isinstance(self.random_state, Integral):
            raise ValueError(f"random_state must be an int or None; got {self.random_state!r}")

    def _design(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:
        return np.hstack([self.scaler_.transform(X), _one_hot(labels, self.classes_)])  # (n, F + K)

    def _fit(self, X: np.ndarray, R: np.ndarray, labels: np.ndarray) -> None:
        self.scaler_ = StandardScaler().fit(X)
        self.r_mean_ = R.mean(axis=0)                                       # (L,)
        scale = float(np.std(R - self.r_mean_))
        self.r_scale_ = scale if scale > 0 else 1.0
        self.early_stopping_ = bool(self.early_stopping) and int(np.ceil(0.1 * len(X))) >= 2
        self.mlp_ = MLPRegressor(hidden_layer_sizes=tuple(int(s) for s in self.hidden_layer_sizes),
                                 alpha=float(self.alpha), max_iter=int(self.max_iter),
                                 early_stopping=self.early_stopping_, random_state=self.random_state)
        Z = (R - self.r_mean_) / self.r_scale_                              # (N, L) standardised
        self.mlp_.fit(self._design(X, labels), Z[:, 0] if self.L_ == 1 else Z)
        self.n_iter_ = int(self.mlp_.n_iter_)

    def _predict(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:
        z = self.mlp_.predict(self._design(X, labels)).reshape(len(X), self.L_)
        return z * self.r_scale_ + self.r_mean_


def __getattr__(name: str) -> object:
    """``copacc.zoo.decoders.Cnn1dDecoder``: the CNN's module before it was :mod:`copacc.zoo.cnn_decoder`, named
    by models logged then (imported on first use: torch stays unloaded otherwise)."""
    if name in ("Cnn1dDecoder", "_Cnn1dNet"):
        from copacc.zoo import cnn_decoder
        return getattr(cnn_decoder, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
