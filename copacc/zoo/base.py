"""The ProfilePredictor contract: context vector -> acceleration profile, as a scikit-learn regressor.

Every model that predicts a profile — the CoP-ACC hybrid and the end-to-end baselines — derives
from :class:`BaseProfilePredictor`. The base class owns the public ``fit`` / ``predict`` (input
validation, shapes, ``n_features_in_``, ``L_``); subclasses write ``_fit(X, A, **kw)`` and
``_predict(X, **kw)`` on validated float arrays (the sktime pattern).

* ``fit(X (N, F), A (N, L), **kw) -> self`` — contexts and profiles (m/s²). A 1-D ``A`` is taken
  as L = 1 (scikit-learn's estimator checks pass 1-D targets) and ``predict`` then returns 1-D.
* ``predict(X (M, F), **kw) -> (M, L)``.

Components whose classifier reads the raw pre-manoeuvre signals take the EventSet's context
windows ``windows`` (N, C, T) as a keyword; :func:`input_kind` tells which input a component needs
(class attribute ``_copacc_input``: ``"features"`` by default, or ``"windows"``).

Examples
--------
>>> import numpy as np
>>> class Zero(BaseProfilePredictor):
...     def _fit(self, X, A): self.zero_ = np.zeros(A.shape[1]); return self
...     def _predict(self, X): return np.tile(self.zero_, (len(X), 1))
>>> Zero().fit(np.ones((4, 2)), np.ones((4, 5))).predict(np.ones((3, 2))).shape
(3, 5)
>>> Zero().fit(np.ones((4, 2)), np.ones(4)).predict(np.ones((3, 2))).shape
(3,)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_is_fitted

__all__ = ["BaseProfilePredictor", "check_inputs", "input_kind"]


def input_kind(estimator: Any) -> str:
    """``"windows"`` if the component reads the context windows (N, C, T), else ``"features"``."""
    return getattr(estimator, "_copacc_input", "features")


def check_inputs(X: Any, A: Any = None, n_features: int | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Validate contexts (N, F) and profiles (N, L): 2-D, finite, aligned; clear errors otherwise."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 2:
        raise ValueError(f"contexts must be a 2-D array (N, F), got shape {X.shape}")
    if len(X) == 0:
        raise ValueError("contexts: 0 samples (N = 0); at least one event is required")
    if X.shape[1] == 0:
        raise ValueError("contexts: 0 features (F = 0); at least one feature is required")
    bad = ~np.isfinite(X).all(axis=1)
    if bad.any():
        raise ValueError(f"contexts have NaN/inf in rows {np.flatnonzero(bad)[:10].tolist()} "
                         f"({bad.sum()} rows); the EventSet build skips such events — check the input")
    if n_features is not None and X.shape[1] != n_features:
        raise ValueError(f"contexts have {X.shape[1]} features, but the model was fitted with {n_features}")
    if A is not None:
        A = np.asarray(A, dtype=float)
        if A.ndim == 1:
            A = A[:, None]
        if A.ndim != 2 or len(A) != len(X):
            raise ValueError(f"profiles must be (N, L) with N = {len(X)}, got shape {A.shape}")
        if not np.isfinite(A).all():
            raise ValueError("profiles contain NaN/inf")
    return X, A


class BaseProfilePredictor(RegressorMixin, BaseEstimator):
    """Base class of every ProfilePredictor (see module docstring)."""

    def fit(self, X: Any, A: Any, **kw: Any) -> "BaseProfilePredictor":
        """Fit on contexts ``X`` (N, F) and profiles ``A`` (N, L); keywords go to ``_fit``."""
        self._target_1d = np.ndim(A) == 1
        X, A = check_inputs(X, A)
        self.n_features_in_ = X.shape[1]
        self.L_ = A.shape[1]
        self._fit(X, A, **kw)
        return self

    def predict(self, X: Any, **kw: Any) -> np.ndarray:
        """Predicted profiles (M, L) (1-D if fitted on a 1-D target)."""
        check_is_fitted(self, "L_")
        X, _ = check_inputs(X, n_features=self.n_features_in_)
        out = np.asarray(self._predict(X, **kw), dtype=float)   # (M, L)
        return out[:, 0] if getattr(self, "_target_1d", False) else out

    def _fit(self, X: np.ndarray, A: np.ndarray, **kw: Any) -> "BaseProfilePredictor":
        raise NotImplementedError

    def _predict(self, X: np.ndarray, **kw: Any) -> np.ndarray:
        raise NotImplementedError

    def __sklearn_tags__(self):  # noqa: D105
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags
