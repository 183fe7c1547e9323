"""Classifiers of the hybrid's context -> cluster-label stage that need more than a plain sklearn config.

The hybrid's classifier is any scikit-learn classifier (``fit(X, y)``, ``predict``,
``predict_proba``); tree ensembles (random forest, XGBoost, histogram gradient boosting) are
configured directly (``conf/model/classifier/``). This module holds the ones that need a wrapper:

:class:`ScaledLogisticRegression`, :class:`ScaledKNeighborsClassifier`
    Logistic regression and k-nearest neighbours on the *standardised* context features (the 11
    features have different units: m/s, m, s, 1/s), as one estimator with a flat ``get_params``
    (a config-built ``Pipeline`` would expose nested ``steps`` and ``<step>__<param>`` names).
:class:`~copacc.zoo.window_classifiers.WindowRocketClassifier` (in :mod:`copacc.zoo.window_classifiers`)
    A raw-signal classifier: it reads the EventSet's pre-manoeuvre context windows W (N, C, T)
    (the build's ``window_channels`` — speed, accel_long, accel_lat, yaw_rate, steering_angle,
    throttle, target_distance, target_rel_speed — sampled at 50 Hz over [t0 - 5 s, t0], T = 251)
    instead of the 11 engineered features: sktime's MiniRocket (or Rocket / MultiRocket) transform
    followed by a standardised linear classifier. It declares the tag ``input = "windows"``
    (:func:`copacc.zoo.base.input_kind`).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> X = np.column_stack([rng.normal(size=60), 1000 * rng.normal(size=60)])   # very different units
>>> y = (X[:, 0] > 0).astype(int)
>>> clf = ScaledLogisticRegression().fit(X, y)
>>> clf.predict_proba(X[:3]).shape, float(clf.score(X, y)) > 0.9
((3, 2), True)
"""

from __future__ import annotations

import logging
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.linear_model import LogisticRegression
from sklearn.neighbors import KNeighborsClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

__all__ = ["ScaledLogisticRegression", "ScaledKNeighborsClassifier"]

_log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------------
# standardised feature classifiers
# --------------------------------------------------------------------------------------------------

class _ScaledClassifier(ClassifierMixin, BaseEstimator):
    """``StandardScaler`` + the classifier of :meth:`_make_classifier`, as one flat estimator.

    Attributes: ``pipeline_`` (the fitted scaler + classifier), ``classes_``, ``n_features_in_``.
    """

    def _make_classifier(self) -> Any:
        raise NotImplementedError

    def fit(self, X: Any, y: Any) -> _ScaledClassifier:
        """Standardise ``X`` (N, F) and fit the classifier on the labels ``y`` (N,). Returns self."""
        X, y = validate_data(self, X, y)
        check_classification_targets(y)
        self.pipeline_ = make_pipeline(StandardScaler(), self._make_classifier()).fit(X, y)
        self.classes_ = self.pipeline_.classes_
        return self

    def _validated(self, X: Any) -> np.ndarray:
        check_is_fitted(self)
        return validate_data(self, X, reset=False)

    def predict(self, X: Any) -> np.ndarray:
        """Predicted labels (M,)."""
        X = self._validated(X)
        return self.pipeline_.predict(X)

    def predict_proba(self, X: Any) -> np.ndarray:
        """Class probabilities (M, n_classes), columns in the order of ``classes_``."""
        X = self._validated(X)
        return self.pipeline_.predict_proba(X)


class ScaledLogisticRegression(_ScaledClassifier):
    """Multinomial logistic regression (L2) on standardised features.

    Parameters
    ----------
    C : float
        Inverse L2 strength (sklearn's ``C``), > 0.
    max_iter : int
        lbfgs iteration budget.
    class_weight : "balanced", dict or None
        As sklearn's (``"balanced"``: inverse class frequencies; the clusters are unbalanced).

    Attributes
    ----------
    pipeline_ : Pipeline
        The fitted ``StandardScaler`` + ``LogisticRegression``.
    classes_ : ndarray
    n_iter_ : ndarray of shape (1,)
        lbfgs iterations run.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[0.0, 10.0], [1.0, 20.0], [2.0, 10.0], [3.0, 20.0]]); y = np.array([0, 0, 1, 1])
    >>> ScaledLogisticRegression(C=10.0).fit(X, y).predict([[0.2, 15.0], [2.8, 15.0]])
    array([0, 1])
    """

    _tags: ClassVar[dict[str, Any]] = {"onnx": True}      # copacc.export.onnx_export knows it

    def __init__(self, C: float = 1.0, max_iter: int = 1000, class_weight: Any = "balanced") -> None:
        self.C = C
        self.max_iter = max_iter
        self.class_weight = class_weight

    def _make_classifier(self) -> LogisticRegression:
        return LogisticRegression(C=self.C, max_iter=self.max_iter, class_weight=self.class_weight)

    def fit(self, X: Any, y: Any) -> ScaledLogisticRegression:
        """Standardise ``X`` (N, F) and fit the logistic regression on ``y`` (N,). Returns self."""
        super().fit(X, y)
        self.n_iter_ = self.pipeline_[-1].n_iter_
        return self

    def decision_function(self, X: Any) -> np.ndarray:
        """Linear scores: (M,) for two classes, (M, n_classes) otherwise."""
        X = self._validated(X)
        return self.pipeline_.decision_function(X)

    def predict_log_proba(self, X: Any) -> np.ndarray:
        """Log class probabilities (M, n_classes)."""
        X = self._validated(X)
        return self.pipeline_.predict_log_proba(X)


class ScaledKNeighborsClassifier(_ScaledClassifier):
    """k-nearest-neighbour vote on standardised features (Euclidean).

    Parameters
    ----------
    n_neighbors : int
        Neighbours voting, >= 1 (at most the number of training events).
    weights : {"uniform", "distance"}
        Vote weights (``"distance"``: 1 / distance).

    Attributes
    ----------
    pipeline_ : Pipeline
        The fitted ``StandardScaler`` + ``KNeighborsClassifier``.
    classes_ : ndarray
    fit_X_ : ndarray of shape (N, F)
        The standardised training contexts (the neighbours; public for the ONNX export).
    fit_y_ : ndarray of shape (N,)
        Their labels.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.array([[0.0, 0.0], [0.1, 900.0], [5.0, 0.0], [5.1, 900.0]]); y = np.array([0, 0, 1, 1])
    >>> ScaledKNeighborsClassifier(n_neighbors=1).fit(X, y).predict([[0.2, 0.0]])
    array([0])
    """

    _tags: ClassVar[dict[str, Any]] = {"onnx": True}      # copacc.export.onnx_export knows it

    def __init__(self, n_neighbors: int = 5, weights: str = "distance") -> None:
        self.n_neighbors = n_neighbors
        self.weights = weights

    def _make_classifier(self) -> KNeighborsClassifier:
        return KNeighborsClassifier(n_neighbors=self.n_neighbors, weights=self.weights)

    def fit(self, X: Any, y: Any) -> ScaledKNeighborsClassifier:
        """Standardise ``X`` (N, F), keep the neighbours, fit the vote on the labels ``y`` (N,). Returns self."""
        super().fit(X, y)
        self.fit_X_ = self.pipeline_[0].transform(np.asarray(X, dtype=float))
        self.fit_y_ = np.asarray(y)
        return self


def __getattr__(name: str) -> object:
    """``copacc.zoo.classifiers.WindowRocketClassifier`` (and its helpers): their module before
    :mod:`copacc.zoo.window_classifiers`, named by models logged then (imported on first use)."""
    if name in ("WindowRocketClassifier", "fill_window_gaps", "_RowSpace", "_make_transform"):
        from copacc.zoo import window_classifiers
        return getattr(window_classifiers, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
