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

:class:`BaseResidualDecoder` owns both public methods (validation, ``n_features_in_``, ``L_``,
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
from sklearn.base import BaseEstimator
from sklearn.linear_model import Ridge
from sklearn.neighbors import NearestNeighbors
from sklearn.neural_network import MLPRegressor
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted, validate_data

from copacc.zoo._params import check_int_param, check_real_param
from copacc.zoo.augment import augment_residuals
from copacc.zoo.base import MultiOutputRegressorMixin

__all__ = ["BaseResidualDecoder", "CentroidDecoder", "RidgeDecoder", "KnnDecoder", "MlpDecoder",
           "augment_residuals", "check_labels", "MIN_TRAIN_EVENTS"]

_log = logging.getLogger(__name__)

MIN_TRAIN_EVENTS = 5
"""Fewest training events a decoder accepts (a split, a scaler and a network need a few)."""


# --------------------------------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------------------------------

def _rows_list(mask: np.ndarray, limit: int = 10) -> str:
    rows = np.flatnonzero(mask)
    s = ", ".join(str(r) for r in rows[:limit])
    return s + (f", ... ({len(rows)} rows)" if len(rows) > limit else "")


def _check_finite_X(X: np.ndarray) -> None:
    bad = ~np.isfinite(X).all(axis=1)
    if bad.any():
        raise ValueError(f"X contains NaN or infinite values in row(s) {_rows_list(bad)}")


def check_labels(labels: Any, n: int, classes: np.ndarray | None = None) -> np.ndarray:
    """Cluster labels as a 1-D int64 array of length ``n``; ``None`` means all zeros (one cluster).

    With ``classes`` (the labels seen in fit), every label must be one of them.

    Examples
    --------
    >>> check_labels([0, 1.0, 2], 3)
    array([0, 1, 2])
    >>> check_labels(None, 2)
    array([0, 0])
    """
    if labels is None:
        lab = np.zeros(n, dtype=np.int64)
    else:
        lab = np.asarray(labels)
        if lab.ndim != 1 or len(lab) != n:
            hint = (" (the decoder API is fit(X, R, labels) / predict(X, labels); was R passed as labels?)"
                    if lab.ndim == 2 else "")
            raise ValueError(f"labels must be a 1-D array of length N = {n} (one per row of X); "
                             f"got shape {lab.shape}{hint}")
        if lab.dtype == bool or not (np.issubdtype(lab.dtype, np.integer) or np.issubdtype(lab.dtype, np.floating)):
            raise ValueError(f"labels must be non-negative integers; got dtype {lab.dtype}")
        if np.issubdtype(lab.dtype, np.floating):
            bad = ~np.isfinite(lab) | (lab != np.round(lab))
            if bad.any():
                raise ValueError(f"labels must be non-negative integers; non-integer value(s) in row(s) "
                                 f"{_rows_list(bad)}")
        lab = lab.astype(np.int64)
        if (lab < 0).any():
            raise ValueError(f"labels must be non-negative integers; negative value(s) in row(s) "
                             f"{_rows_list(lab < 0)}")
    if classes is not None:
        unseen = np.setdiff1d(np.unique(lab), classes)
        if len(unseen):
            note = " (labels=None means label 0)" if labels is None else ""
            raise ValueError(f"label(s) {unseen.tolist()} were never seen in fit (known labels: "
                             f"{classes.tolist()}){note}")
    return lab


def _one_hot(lab: np.ndarray, classes: np.ndarray) -> np.ndarray:
    """(n, K) indicator of ``lab`` among the (sorted) ``classes``."""
    return (lab[:, None] == classes[None, :]).astype(np.float64)


# --------------------------------------------------------------------------------------------------
# the contract
# --------------------------------------------------------------------------------------------------

class BaseResidualDecoder(MultiOutputRegressorMixin, BaseEstimator):
    """Base class of the residual decoders: public ``fit`` / ``predict`` over ``_fit`` / ``_predict``.

    Attributes set by :meth:`fit`: ``n_features_in_`` (F), ``L_`` (points per residual curve),
    ``classes_`` (sorted labels seen, int). Subclasses may override ``_check_params`` (called first
    in :meth:`fit`) to validate constructor arguments.
    """

    _tags: ClassVar[dict[str, Any]] = {"input": "features+labels"}

    def fit(self, X: Any, y: Any, labels: Any = None) -> BaseResidualDecoder:
        """Fit on contexts and residual curves.

        Parameters
        ----------
        X : array-like of shape (N, F)
            Context vectors (finite), N >= 5.
        y : array-like of shape (N, L) or (N,)
            Residual curves ``R`` (m/s^2), e.g. ``a_i - a*_{y_i}``; 1-D means L = 1.
        labels : array-like of shape (N,), optional
            Non-negative integer cluster labels the residuals refer to; None: one cluster (all 0).

        Returns
        -------
        self
        """
        self._check_params()
        X, R = validate_data(self, X, y, multi_output=True, y_numeric=True, ensure_all_finite=False,
                             dtype=np.float64)
        _check_finite_X(X)
        self._target_1d = R.ndim == 1
        R = np.asarray(R, dtype=np.float64).reshape(len(X), -1)           # (N, L)
        if len(X) < MIN_TRAIN_EVENTS:
            raise ValueError(f"{type(self).__name__} needs at least {MIN_TRAIN_EVENTS} training events; "
                             f"got n_samples = {len(X)}")
        lab = check_labels(labels, len(X))
        self.L_ = R.shape[1]
        self.classes_ = np.unique(lab)
        self._fit(X, R, lab)
        return self

    def predict(self, X: Any, labels: Any = None) -> np.ndarray:
        """Predicted residual curves.

        Parameters
        ----------
        X : array-like of shape (M, F)
            Context vectors (finite), same F as in :meth:`fit`.
        labels : array-like of shape (M,), optional
            Cluster labels (e.g. the classifier's), each seen in :meth:`fit`; None: all 0.

        Returns
        -------
        ndarray of shape (M, L_), or (M,) if fitted on a 1-D target
            Residuals (m/s^2); add the centroid of the label to obtain the profile.
        """
        check_is_fitted(self)
        X = validate_data(self, X, reset=False, ensure_all_finite=False, ensure_min_samples=0, dtype=np.float64)
        _check_finite_X(X)
        lab = check_labels(labels, len(X), self.classes_)
        out = np.zeros((0, self.L_)) if len(X) == 0 else np.asarray(self._predict(X, lab), dtype=np.float64)
        return out[:, 0] if self._target_1d else out

    def _check_params(self) -> None:
        """Validate constructor arguments (clear errors naming the parameter)."""

    def _fit(self, X: np.ndarray, R: np.ndarray, labels: np.ndarray) -> None:  # X (N, F), R (N, L)
        raise NotImplementedError

    def _predict(self, X: np.ndarray, labels: np.ndarray) -> np.ndarray:      # -> (M, L)
        raise NotImplementedError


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
