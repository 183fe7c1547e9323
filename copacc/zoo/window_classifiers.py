"""The raw-signal classifier of the hybrid's context -> cluster-label stage: MiniRocket on the context windows.

:class:`WindowRocketClassifier` reads the EventSet's pre-manoeuvre context windows W (N, C, T) (the
build's ``window_channels`` — speed, accel_long, accel_lat, yaw_rate, steering_angle, throttle,
target_distance, target_rel_speed — sampled at 50 Hz over [t0 - 5 s, t0], T = 251) instead of the 11
engineered features: sktime's MiniRocket (or Rocket / MultiRocket) transform followed by a
standardised linear classifier. It declares the tag ``input = "windows"``
(:func:`copacc.zoo.base.input_kind`). The feature classifiers are in :mod:`copacc.zoo.classifiers`.

Examples
--------
>>> import numpy as np
>>> W = np.array([[[1.0, np.nan, 3.0]]])                 # (N=1, C=1, T=3), one gap
>>> fill_window_gaps(W).tolist()
[[[1.0, 2.0, 3.0]]]
"""

from __future__ import annotations

import logging
from numbers import Integral, Real
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin, TransformerMixin
from sklearn.linear_model import LogisticRegression, RidgeClassifierCV
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.metaestimators import available_if
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

__all__ = ["WindowRocketClassifier", "fill_window_gaps"]

_log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------------
# raw-signal classifier
# --------------------------------------------------------------------------------------------------

def fill_window_gaps(W: np.ndarray, fill_value: float = 0.0) -> np.ndarray:
    """Windows (N, C, T) with every NaN/inf replaced, per event and channel.

    Interior gaps are linearly interpolated between the neighbouring valid samples, leading and
    trailing gaps take the first / last valid value (edge fill; in the EventSet the radar target
    channels are NaN until a target is acquired), and a channel with no valid sample at all becomes
    the constant ``fill_value``. The ROCKET-family kernels have zero-sum weights (MiniRocket,
    MultiRocket) or are applied to per-series normalised input (Rocket), so a constant channel gives
    the same features whatever the constant; 0 is just a neutral choice. The input is not modified.

    Examples
    --------
    >>> import numpy as np
    >>> W = np.array([[[np.nan, 1.0, np.nan, 3.0, np.nan], [np.nan] * 5]])
    >>> fill_window_gaps(W)
    array([[[1., 1., 2., 3., 3.],
            [0., 0., 0., 0., 0.]]])
    """
    W = np.array(W, dtype=np.float64)                               # a copy
    ok = np.isfinite(W)
    if ok.all():
        return W
    t = np.arange(W.shape[2], dtype=np.float64)
    for n, c in zip(*np.nonzero(~ok.all(axis=2))):                  # only the series with gaps
        valid = ok[n, c]
        W[n, c] = np.interp(t, t[valid], W[n, c, valid]) if valid.any() else fill_value
    return W


class _RowSpace(TransformerMixin, BaseEstimator):
    """Coordinates in the row space of the (centred) training features: (n, D) -> (n, r), r <= N.

    An L2-penalised linear model's weights lie in the span of the training rows (the loss only sees
    ``Z w``, and a component orthogonal to every row adds penalty only), so fitting it on these
    r <= N coordinates gives the same decision function as on the D >> N ROCKET features, at a
    fraction of the cost (the SVD of an N x D matrix instead of many solver passes over it).
    """

    def fit(self, Z: np.ndarray, y: Any = None) -> _RowSpace:
        # SVD of the tall Z.T (D, N): its left singular vectors span the row space of Z (LAPACK on the
        # wide Z itself was ~50x slower with 2 OpenBLAS threads)
        u, s, _ = np.linalg.svd(np.asarray(Z).T, full_matrices=False)   # u (D, min(N, D))
        keep = s > s.max(initial=0.0) * max(Z.shape) * np.finfo(np.float64).eps
        self.components_ = np.ascontiguousarray(u[:, keep].T)           # (r, D) orthonormal rows
        return self

    def transform(self, Z: np.ndarray) -> np.ndarray:
        return Z @ self.components_.T                                   # (n, r)


_TRANSFORMS = ("minirocket", "rocket", "multirocket")
_HEADS = ("logistic", "ridge")
_MIN_T = 9          # MiniRocket's kernels have length 9


def _make_transform(name: str, n_kernels: int, random_state: int | None, n_jobs: int) -> Any:
    """The sktime ROCKET-family transformer (imported lazily: sktime is slow to import)."""
    from sktime.transformations.panel import rocket

    if name == "minirocket":
        return rocket.MiniRocketMultivariate(num_kernels=n_kernels, random_state=random_state, n_jobs=n_jobs)
    if name == "multirocket":
        return rocket.MultiRocketMultivariate(num_kernels=n_kernels, random_state=random_state, n_jobs=n_jobs)
    return rocket.Rocket(num_kernels=n_kernels, random_state=random_state, n_jobs=n_jobs)


class WindowRocketClassifier(ClassifierMixin, BaseEstimator):
    """Cluster label from the raw pre-manoeuvre windows: ROCKET-family features + a linear classifier.

    ``fit(W, y)`` / ``predict(W)`` / ``predict_proba(W)`` with ``W`` the EventSet's context windows
    (N, C, T) — not the 11 context features (a 2-D input is a ``ValueError``). Steps:

    1. **Gaps.** NaN samples (the radar target channels before a target is acquired, logging gaps)
       are filled per event and channel by :func:`fill_window_gaps` (linear interpolation inside,
       edge values at the ends, 0 for an all-NaN channel).
    2. **Transform.** sktime's ``MiniRocketMultivariate`` (``variant="minirocket"``, ~``n_kernels``
       features: proportions of positive values of dilated convolutions), ``MultiRocketMultivariate``
       (4 pooling operators, on the series and their differences) or ``Rocket`` (2 features per
       kernel), fitted on the training windows only. Seeded by ``random_state``.
    3. **Head.** ``StandardScaler``, then the features are expressed in the row space of the
       training features (r <= N coordinates instead of ~10 000; exact for an L2-penalised linear
       model, and ~50x faster), then ``head="logistic"``: L2 logistic regression with
       ``C = 1 / alpha`` (``predict_proba`` available), or ``head="ridge"``:
       ``RidgeClassifierCV`` over ``alphas = logspace(-3, 3, 10)`` (the ROCKET papers' choice;
       ``alpha`` unused; no ``predict_proba``, so the hybrid pipeline's probabilities and SHAP
       values are unavailable with it).

    The first fit in a fresh environment compiles sktime's numba kernels (~20 s, cached on disk
    afterwards); later fits on (107, 8, 251) take about a second.

    Parameters
    ----------
    n_kernels : int
        Number of kernels (MiniRocket rounds it down to a multiple of 84), >= 84.
    variant : {"minirocket", "rocket", "multirocket"}
        The transform. (Not named ``transform``: an attribute of that name makes scikit-learn
        take the classifier for a transformer.)
    head : {"logistic", "ridge"}
    alpha : float
        L2 strength of the logistic head on the standardised features (``C = 1 / alpha``), > 0.
    class_weight : "balanced", dict or None
        Class weights of the head.
    random_state : int or None
        Seed of the kernels (the heads are deterministic).
    n_jobs : int
        Threads of the transform.

    Attributes
    ----------
    transformer_ : sktime transformer
    head_ : Pipeline
        ``StandardScaler`` + the row-space projection + the linear classifier.
    classes_ : ndarray
    n_channels_in_, n_timepoints_in_ : int
        C and T seen in :meth:`fit`.
    n_features_out_ : int
        Number of ROCKET features.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> t = np.linspace(0, 1, 40)
    >>> y = np.arange(20) % 2
    >>> W = rng.normal(scale=0.1, size=(20, 2, 40)) + (y[:, None, None] * t)   # class 1 has a ramp
    >>> W[0, 1, :10] = np.nan                                                    # a gap
    >>> clf = WindowRocketClassifier(n_kernels=168, random_state=0).fit(W, y)
    >>> clf.predict_proba(W[:3]).shape
    (3, 2)
    """

    _tags: ClassVar[dict[str, Any]] = {"input": "windows", "requires": "sktime", "cost": "slow"}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"random_state": 0}


    def __init__(self, n_kernels: int = 10_000, variant: str = "minirocket", head: str = "logistic",
                 alpha: float = 1.0, class_weight: Any = "balanced", random_state: int | None = None,
                 n_jobs: int = 1) -> None:
        self.n_kernels = n_kernels
        self.variant = variant
        self.head = head
        self.alpha = alpha
        self.class_weight = class_weight
        self.random_state = random_state
        self.n_jobs = n_jobs

    # ---------------------------------------------------------------------------------------------
    def _check_params(self) -> None:
        if not (isinstance(self.n_kernels, Integral) and not isinstance(self.n_kernels, bool)
                and self.n_kernels >= 84):
            raise ValueError(f"n_kernels must be an integer >= 84; got {self.n_kernels!r}")
        if self.variant not in _TRANSFORMS:
            raise ValueError(f"variant must be one of {_TRANSFORMS}; got {self.variant!r}")
        if self.head not in _HEADS:
            raise ValueError(f"head must be one of {_HEADS}; got {self.head!r}")
        if not (isinstance(self.alpha, Real) and not isinstance(self.alpha, bool) and self.alpha > 0):
            raise ValueError(f"alpha must be a number > 0; got {self.alpha!r}")
        if self.random_state is not None and not isinstance(self.random_state, Integral):
            raise ValueError(f"random_state must be an int or None; got {self.random_state!r}")
        if not (isinstance(self.n_jobs, Integral) and (self.n_jobs >= 1 or self.n_jobs == -1)):
            raise ValueError(f"n_jobs must be a positive integer or -1; got {self.n_jobs!r}")

    def _check_windows(self, W: Any, reset: bool) -> np.ndarray:
        """W as a float64 (N, C, T) array with gaps filled; clear errors otherwise."""
        if hasattr(W, "toarray") or hasattr(W, "tocsr"):
            raise TypeError("WindowRocketClassifier needs dense context windows (N, C, T); got a sparse matrix")
        try:
            W = np.asarray(W, dtype=np.float64)
        except (TypeError, ValueError) as e:
            raise ValueError(f"context windows W must be numeric (N, C, T); {e}") from e
        if W.ndim != 3:
            raise ValueError(f"WindowRocketClassifier needs the EventSet's context windows W of shape (N, C, T) "
                             f"(events, channels, samples), not {W.ndim}-D input of shape {W.shape}; "
                             f"pass EventSet.windows, not the context features")
        N, C, T = W.shape
        if N == 0:
            raise ValueError(f"context windows W: 0 events (shape {W.shape}); at least one is required")
        if reset:
            if C < 1 or T < _MIN_T:
                raise ValueError(f"context windows W need C >= 1 channels and T >= {_MIN_T} samples; "
                                 f"got shape {W.shape}")
        elif (C, T) != (self.n_channels_in_, self.n_timepoints_in_):
            raise ValueError(f"context windows W have (C, T) = ({C}, {T}), but the classifier was fitted "
                             f"with ({self.n_channels_in_}, {self.n_timepoints_in_})")
        return fill_window_gaps(W)

    def _features(self, W: np.ndarray) -> np.ndarray:
        Z = self.transformer_.transform(W)
        return np.asarray(getattr(Z, "to_numpy", lambda: Z)(), dtype=np.float64)   # (N, n_features_out)

    # ---------------------------------------------------------------------------------------------
    def fit(self, W: Any, y: Any) -> WindowRocketClassifier:
        """Fit the transform and the head on windows ``W`` (N, C, T) and labels ``y`` (N,). Returns self."""
        self._check_params()
        W = self._check_windows(W, reset=True)
        y = np.asarray(y)
        if y.ndim != 1 or len(y) != len(W):
            raise ValueError(f"y must be 1-D with one label per window (N = {len(W)}); got shape {y.shape}")
        check_classification_targets(y)
        if len(np.unique(y)) < 2:
            raise ValueError(f"WindowRocketClassifier needs at least 2 classes in y; got 1 class ({y[0]!r})")
        self.n_channels_in_, self.n_timepoints_in_ = W.shape[1], W.shape[2]
        self.transformer_ = _make_transform(self.variant, int(self.n_kernels), self.random_state,
                                            int(self.n_jobs)).fit(W)
        Z = self._features(W)
        self.n_features_out_ = Z.shape[1]
        if self.head == "logistic":
            clf = LogisticRegression(C=1.0 / float(self.alpha), max_iter=1000, class_weight=self.class_weight)
        else:
            clf = RidgeClassifierCV(alphas=np.logspace(-3, 3, 10), class_weight=self.class_weight)
        self.head_: Pipeline = make_pipeline(StandardScaler(), _RowSpace(), clf).fit(Z, y)
        self.classes_ = self.head_.classes_
        return self

    def _transform(self, W: Any) -> np.ndarray:
        check_is_fitted(self)
        return self._features(self._check_windows(W, reset=False))

    def predict(self, W: Any) -> np.ndarray:
        """Predicted labels (M,) for windows ``W`` (M, C, T)."""
        Z = self._transform(W)
        return self.head_.predict(Z)

    def decision_function(self, W: Any) -> np.ndarray:
        """Linear scores of the head: (M,) for two classes, (M, n_classes) otherwise."""
        Z = self._transform(W)
        return self.head_.decision_function(Z)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.two_d_array = False        # (N, C, T) windows only: sklearn's checks skip it
        tags.input_tags.three_d_array = True
        tags.input_tags.allow_nan = True           # gaps are filled (fill_window_gaps)
        return tags

    def _has_proba(self) -> bool:
        return self.head == "logistic"

    @available_if(_has_proba)
    def predict_proba(self, W: Any) -> np.ndarray:
        """Class probabilities (M, n_classes) (``head="logistic"`` only)."""
        Z = self._transform(W)
        return self.head_.predict_proba(Z)
