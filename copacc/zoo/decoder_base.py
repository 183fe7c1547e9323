"""The residual decoders' contract: input checks and :class:`BaseResidualDecoder`, whose public ``fit`` /
``predict`` every decoder inherits.

Every residual decoder is a scikit-learn multi-output regressor with the cluster label as an optional
fit/predict argument: ``fit(X (N, F), y (N, L), labels (N,) = None) -> self`` (``y``: the residual
curves R, m/s^2; ``labels=None``: one cluster) and ``predict(X (M, F), labels (M,) = None) -> (M, L)``.
:class:`BaseResidualDecoder` validates, sets ``n_features_in_``, ``L_`` and ``classes_``; a subclass
writes ``_fit(X, R, labels)`` and ``_predict(X, labels)`` on validated float arrays. The decoders
themselves: :mod:`copacc.zoo.decoders` (centroid, ridge, kNN, MLP), :mod:`copacc.zoo.cnn_decoder`,
:mod:`copacc.zoo.gp_decoder`.

Examples
--------
>>> import numpy as np
>>> check_labels(None, 3).tolist()                       # no labels: one cluster
[0, 0, 0]
>>> check_labels([1, 2, 1], 3, classes=np.array([1, 2])).tolist()
[1, 2, 1]
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator
from sklearn.utils.validation import check_is_fitted, validate_data

from copacc.zoo.base import MultiOutputRegressorMixin

__all__ = ["BaseResidualDecoder", "check_labels", "MIN_TRAIN_EVENTS"]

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
