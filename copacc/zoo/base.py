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
(its class tag ``input``, :mod:`copacc.zoo.tags`: ``"windows"`` or another kind).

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

from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils.validation import check_array, check_is_fitted

__all__ = ["BaseProfilePredictor", "MultiOutputRegressorMixin", "check_inputs", "input_kind", "needs_windows", "pack_inputs", "PackedInputs"]


def input_kind(estimator: Any) -> str:
    """``"windows"`` if the component reads the context windows (N, C, T), else ``"features"``."""
    from copacc.zoo.tags import class_tags
    return "windows" if class_tags(estimator)["input"] == "windows" else "features"


def check_inputs(X: Any, A: Any = None, n_features: int | None = None,
                 estimator: Any = None) -> tuple[np.ndarray, np.ndarray | None]:
    """Validate contexts (N, F) and profiles (N, L): 2-D, finite, aligned; clear errors otherwise.

    Dense numeric arrays only (scikit-learn's ``check_array`` messages for sparse, complex, 1-D or
    empty input); NaN/inf rows are listed by number.
    """
    X = check_array(X, dtype=np.float64, ensure_all_finite=False, input_name="X (contexts)")
    bad = ~np.isfinite(X).all(axis=1)
    if bad.any():
        raise ValueError(f"contexts have NaN/inf in rows {np.flatnonzero(bad)[:10].tolist()} "
                         f"({bad.sum()} rows); the EventSet build skips such events — check the input")
    if n_features is not None and X.shape[1] != n_features:
        name = type(estimator).__name__ if estimator is not None else "the model"
        raise ValueError(f"X has {X.shape[1]} features, but {name} is expecting {n_features} features as input "
                         f"(the context vector it was fitted with)")
    if A is not None:
        A = check_array(A, dtype=np.float64, ensure_2d=False, ensure_all_finite=False, input_name="y (profiles)")
        if A.ndim == 1:
            A = A[:, None]
        if A.ndim != 2 or len(A) != len(X):
            raise ValueError(f"profiles must be (N, L) with N = {len(X)}, got shape {A.shape}")
        if not np.isfinite(A).all():
            raise ValueError("profiles contain NaN/inf")
    return X, A


class MultiOutputRegressorMixin(RegressorMixin):
    """A regressor of whole curves: scikit-learn tags for multi-output (and single-output) targets."""

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        tags.target_tags.single_output = True
        return tags


class BaseProfilePredictor(MultiOutputRegressorMixin, BaseEstimator):
    """Base class of every ProfilePredictor (see module docstring)."""

    _tags: ClassVar[dict[str, Any]] = {"input": "features", "family": "end_to_end"}

    def fit(self, X: Any, y: Any, **kw: Any) -> BaseProfilePredictor:
        """Fit on contexts ``X`` (N, F) and profiles ``y`` (N, L) (called A in the docs); keywords go to ``_fit``."""
        if y is None:
            raise ValueError(f"{type(self).__name__} requires y to be passed, but the target y is None "
                             f"(the profiles A, (N, L))")
        X, A = check_inputs(X, y)
        self._target_1d = np.asarray(y).ndim == 1
        self.n_features_in_ = X.shape[1]
        self.L_ = A.shape[1]
        self._fit(X, A, **kw)
        return self

    def predict(self, X: Any, **kw: Any) -> np.ndarray:
        """Predicted profiles (M, L) (1-D if fitted on a 1-D target)."""
        check_is_fitted(self, "L_")
        X, _ = check_inputs(X, n_features=self.n_features_in_, estimator=self)
        out = np.asarray(self._predict(X, **kw), dtype=float)   # (M, L)
        return out[:, 0] if getattr(self, "_target_1d", False) else out

    def _fit(self, X: np.ndarray, A: np.ndarray, **kw: Any) -> BaseProfilePredictor:
        raise NotImplementedError

    def _predict(self, X: np.ndarray, **kw: Any) -> np.ndarray:
        raise NotImplementedError


def needs_windows(model: Any) -> bool:
    """Whether ``model`` (or its classifier) reads the context windows (N, C, T)."""
    return input_kind(model) == "windows" or bool(getattr(model, "uses_windows", False))


def pack_inputs(X: np.ndarray, windows: np.ndarray) -> np.ndarray:
    """One 2-D array ``[contexts (N, F) | windows flattened (N, C*T)]`` (for MLflow's pyfunc input)."""
    return np.hstack([np.asarray(X, float), np.asarray(windows, float).reshape(len(X), -1)])


class PackedInputs:
    """A fitted window-reading model behind a single 2-D input, for MLflow's pyfunc ``predict``.

    ``predict(P)`` with ``P = pack_inputs(X, windows)`` calls ``model.predict(X, windows=W)``.

    Examples
    --------
    >>> class Echo:
    ...     def predict(self, X, windows): return windows.sum(axis=(1, 2)) + X[:, 0]
    >>> P = pack_inputs(np.ones((2, 3)), np.ones((2, 2, 4)))
    >>> PackedInputs(Echo(), 3, (2, 4)).predict(P).tolist()
    [9.0, 9.0]
    """

    def __init__(self, model: Any, n_features: int, window_shape: tuple[int, int]) -> None:
        self.model = model
        self.n_features = n_features
        self.window_shape = tuple(window_shape)

    def predict(self, P: Any) -> np.ndarray:
        P = np.asarray(P, float)
        c, t = self.window_shape
        if P.ndim != 2 or P.shape[1] != self.n_features + c * t:
            raise ValueError(f"packed input must be (N, {self.n_features} + {c}*{t}), got shape {P.shape}")
        return self.model.predict(P[:, :self.n_features], windows=P[:, self.n_features:].reshape(len(P), c, t))
