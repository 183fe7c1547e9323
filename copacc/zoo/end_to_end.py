"""End-to-end point baselines: one regressor from the context x (F,) to the whole profile a (L,), no clusters.

The paper (Section II) contrasts CoP-ACC with end-to-end regressors that map the situation straight to
an acceleration trajectory — Gaussian process regression (Wang 2022), Gaussian mixture regression
(Lefèvre 2016), neural networks (Nava 2019) — and argues that they regress to the mean and smooth out
the drivers' acceleration peaks. These are those baselines, as ProfilePredictors
(:class:`~copacc.zoo.base.BaseProfilePredictor`): ``fit(X (N, F), A (N, L))``, ``predict(X (M, F)) ->
(M, L)`` in m/s².

:class:`MeanProfile`
    The null model: the mean training profile, whatever the context.
:class:`RidgeProfile`
    Multi-output ridge regression on the standardised context.
:class:`KnnProfile`
    k-nearest-neighbour regression on the standardised context.
:class:`~copacc.zoo.probabilistic.GprProfile`
    Gaussian process regression (ARD RBF kernel) on a PCA basis of the profiles (in
    :mod:`copacc.zoo.probabilistic`).
:class:`~copacc.zoo.probabilistic.GmrProfile`
    Gaussian mixture regression: a GMM on the joint (context, PCA scores), predicted as E[a | x] (in
    :mod:`copacc.zoo.probabilistic`).
:class:`~copacc.zoo.mlp_profile.MlpProfile`
    A torch MLP (in :mod:`copacc.zoo.mlp_profile`, so that this module does not import torch).

**Predictive distributions.** The three point models here return, from ``predict_dist(X)``
(:class:`~copacc.zoo.distribution.ProfileDistribution`), one documented homoscedastic Gaussian per
event: mean ``predict(x)``, per-point standard deviation ``loo_std_`` — the RMS over the training
events of their exact **leave-one-out** residuals (closed forms, no refits: the mean's
``(a_i − ā) N/(N − 1)``, ridge's ``e_i / (1 − h_ii)`` with the hat matrix's leverages, kNN's
prediction from the neighbours other than the event itself). Out of sample, unlike the training
residuals (zero for a distance-weighted kNN). The same spread for every context: a residual
spread, not a model of where the prediction is uncertain. The null model's distribution is the
training profiles' own (climatology: the reference a CRPS skill score is measured against).

Every model standardises the context first (the 11 features have different units: m/s, m, s), and
everything is learnt from the data given to ``fit`` only (so a cross-validation fold stays leak-free).

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> X = rng.normal(size=(30, 3))
>>> A = X[:, :1] * np.sin(np.linspace(0, np.pi, 20))          # (30, 20) profiles
>>> [type(m).__name__ for m in (MeanProfile(), RidgeProfile(), KnnProfile())
...  if m.fit(X, A).predict(X[:2]).shape == (2, 20)]
['MeanProfile', 'RidgeProfile', 'KnnProfile']
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from sklearn.linear_model import Ridge
from sklearn.neighbors import KNeighborsRegressor
from sklearn.preprocessing import StandardScaler
from sklearn.utils.validation import check_is_fitted

from copacc.zoo._params import check_choice, check_int_param, check_real_param
from copacc.zoo.base import BaseProfilePredictor
from copacc.zoo.distribution import PredictiveDistributionMixin, ProfileDistribution, gaussian

__all__ = ["MeanProfile", "RidgeProfile", "KnnProfile"]


def _loo_std(R: np.ndarray) -> np.ndarray:
    """RMS over events of leave-one-out residuals (N', L) -> (L,), m/s²; NaN without any."""
    if len(R) == 0:
        return np.full(R.shape[1], np.nan)
    return np.maximum(np.sqrt(np.mean(R ** 2, axis=0)), 1e-9)


class _LooGaussian(PredictiveDistributionMixin):
    """``predict_dist``: N(predict(x), loo_std_²) per point (see the module docstring)."""

    def _predict_dist(self, X: np.ndarray) -> ProfileDistribution:
        check_is_fitted(self, "loo_std_")
        if not np.isfinite(self.loo_std_).all():
            raise ValueError(f"{type(self).__name__}: no leave-one-out residuals (fitted on {self.n_train_} "
                             f"event(s)): no predictive distribution")
        return gaussian(np.asarray(self._predict(X), float), self.loo_std_)

# --------------------------------------------------------------------------------------------------
# the null model, ridge, kNN
# --------------------------------------------------------------------------------------------------

class MeanProfile(_LooGaussian, BaseProfilePredictor):
    """The null model: predicts the mean training profile for every context.

    Any model that does not beat it has learnt nothing from the context.

    Attributes
    ----------
    mean_ : ndarray of shape (L,)
        Mean training profile (m/s²).
    loo_std_ : ndarray of shape (L,)
        RMS leave-one-out residual per point (m/s²), the spread of ``predict_dist``.

    Examples
    --------
    >>> import numpy as np
    >>> m = MeanProfile().fit(np.zeros((2, 3)), np.array([[0.0, 1.0], [2.0, 3.0]]))
    >>> m.predict(np.ones((3, 3)))
    array([[1., 2.],
           [1., 2.],
           [1., 2.]])
    >>> m.loo_std_.tolist()                                      # |a_i − ā| N/(N − 1)
    [2.0, 2.0]
    """

    _tags: ClassVar[dict[str, Any]] = {"onnx": True}      # copacc.export.onnx_export knows it

    def __init__(self) -> None:
        pass

    def _fit(self, X: np.ndarray, A: np.ndarray) -> MeanProfile:
        self.mean_ = A.mean(axis=0)                              # (L,)
        N = len(A)
        self.n_train_ = N
        self.loo_std_ = _loo_std((A - self.mean_) * (N / (N - 1)) if N > 1 else A[:0])   # (L,)
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        return np.tile(self.mean_, (len(X), 1))                  # (M, L)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.regressor_tags.poor_score = True                    # ignores X by design
        return tags


class RidgeProfile(_LooGaussian, BaseProfilePredictor):
    """Multi-output ridge regression ``a = W x_std + b`` on the standardised context.

    One ridge problem per profile point, all sharing ``alpha``; the penalty acts on the
    standardised features, so it treats a speed (m/s) and a distance (m) alike.

    Parameters
    ----------
    alpha : float, default=1.0
        L2 penalty (>= 0; 0 is ordinary least squares).

    Attributes
    ----------
    scaler_ : StandardScaler
        Context standardisation, from the training data.
    ridge_ : Ridge
        The fitted multi-output ridge; ``ridge_.coef_`` is (L, F) in m/s² per standard deviation.
    loo_std_ : ndarray of shape (L,)
        RMS leave-one-out residual per point (m/s²): ``e_i / (1 − h_ii)``, with the leverages of the
        ridge hat matrix (intercept unpenalised, the scaler held fixed); events of leverage 1 have no
        such residual and are left out.

    Examples
    --------
    >>> import numpy as np
    >>> X = np.arange(10.0)[:, None]
    >>> A = np.hstack([2 * X, -X + 1])                           # (10, 2), exactly linear
    >>> np.round(RidgeProfile(alpha=1e-9).fit(X, A).predict([[20.0]]), 6)
    array([[ 40., -19.]])
    """

    _tags: ClassVar[dict[str, Any]] = {"onnx": True}      # copacc.export.onnx_export knows it

    def __init__(self, alpha: float = 1.0) -> None:
        self.alpha = alpha

    def _fit(self, X: np.ndarray, A: np.ndarray) -> RidgeProfile:
        alpha = check_real_param("alpha", self.alpha, 0.0)
        self.scaler_ = StandardScaler().fit(X)
        Xs = self.scaler_.transform(X)                           # (N, F)
        self.ridge_ = Ridge(alpha=alpha).fit(Xs, A)
        Xc = Xs - Xs.mean(axis=0)
        G = np.linalg.pinv(Xc.T @ Xc + alpha * np.eye(Xs.shape[1]))                 # (F, F)
        h = 1.0 / len(X) + np.einsum("if,fg,ig->i", Xc, G, Xc)                     # (N,) leverages
        ok = h < 1.0 - 1e-9
        e = A - self.ridge_.predict(Xs).reshape(A.shape)                            # (N, L)
        self.n_train_ = len(X)
        self.loo_std_ = _loo_std(e[ok] / (1.0 - h[ok, None]))
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        return self.ridge_.predict(self.scaler_.transform(X)).reshape(len(X), -1)   # (M, L)


class KnnProfile(_LooGaussian, BaseProfilePredictor):
    """k-nearest-neighbour regression on the standardised context: the (weighted) mean profile of
    the k training events with the closest context (Euclidean distance in standard deviations).

    Parameters
    ----------
    n_neighbors : int, default=5
        Number of neighbours (>= 1); clipped to the number of training events.
    weights : {"distance", "uniform"}, default="distance"
        Neighbour weights: inverse distance (an exact match takes all the weight) or equal.

    Attributes
    ----------
    n_neighbors_ : int
        Neighbours actually used, ``min(n_neighbors, N)``.
    scaler_ : StandardScaler
    knn_ : KNeighborsRegressor
    loo_std_ : ndarray of shape (L,)
        RMS leave-one-out residual per point (m/s²): each training event predicted from its
        ``min(n_neighbors, N − 1)`` nearest *other* events, with the same weights.

    Examples
    --------
    >>> import numpy as np
    >>> X, A = np.array([[0.0], [1.0], [10.0]]), np.array([[0.0, 0.0], [1.0, 1.0], [5.0, 5.0]])
    >>> KnnProfile(n_neighbors=1).fit(X, A).predict([[0.9]])
    array([[1., 1.]])
    >>> KnnProfile(n_neighbors=50).fit(X, A).n_neighbors_
    3
    """

    def __init__(self, n_neighbors: int = 5, weights: str = "distance") -> None:
        self.n_neighbors = n_neighbors
        self.weights = weights

    def _fit(self, X: np.ndarray, A: np.ndarray) -> KnnProfile:
        k = check_int_param("n_neighbors", self.n_neighbors, 1)
        weights = check_choice("weights", self.weights, ("distance", "uniform"))
        self.n_neighbors_ = min(k, len(X))
        self.scaler_ = StandardScaler().fit(X)
        Xs = self.scaler_.transform(X)
        self.knn_ = KNeighborsRegressor(n_neighbors=self.n_neighbors_, weights=weights).fit(Xs, A)
        self.n_train_ = len(X)
        self.loo_std_ = _loo_std(_knn_loo_residuals(self.knn_, Xs, A, min(k, len(X) - 1), weights))
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        return self.knn_.predict(self.scaler_.transform(X)).reshape(len(X), -1)     # (M, L)


def _knn_loo_residuals(knn: KNeighborsRegressor, Xs: np.ndarray, A: np.ndarray, k: int,
                       weights: str) -> np.ndarray:
    """Leave-one-out residuals (N, L) of a kNN regression: each row from its k nearest other rows,
    weighted as the regressor weighs (inverse distance, an exact match taking all the weight)."""
    N = len(Xs)
    if k < 1:
        return A[:0]
    dist, idx = knn.kneighbors(Xs, n_neighbors=k + 1)            # (N, k + 1), usually itself first
    keep = idx != np.arange(N)[:, None]
    keep[keep.all(axis=1), -1] = False                          # itself not among them (ties): drop the farthest
    dist = dist[keep].reshape(N, k)
    idx = idx[keep].reshape(N, k)
    if weights == "uniform":
        w = np.ones_like(dist)
    else:
        with np.errstate(divide="ignore"):
            w = 1.0 / dist
        exact = np.isinf(w).any(axis=1)
        w[exact] = np.isinf(w[exact]).astype(float)
    pred = np.einsum("nk,nkl->nl", w, A[idx]) / w.sum(axis=1, keepdims=True)    # (N, L)
    return A - pred
