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

import numpy as np
from sklearn.linear_model import Ridge
from sklearn.neighbors import KNeighborsRegressor
from sklearn.preprocessing import StandardScaler

from copacc.zoo._params import check_choice, check_int_param, check_real_param
from copacc.zoo.base import BaseProfilePredictor

__all__ = ["MeanProfile", "RidgeProfile", "KnnProfile"]

# --------------------------------------------------------------------------------------------------
# the null model, ridge, kNN
# --------------------------------------------------------------------------------------------------

class MeanProfile(BaseProfilePredictor):
    """The null model: predicts the mean training profile for every context.

    Any model that does not beat it has learnt nothing from the context.

    Attributes
    ----------
    mean_ : ndarray of shape (L,)
        Mean training profile (m/s²).

    Examples
    --------
    >>> import numpy as np
    >>> m = MeanProfile().fit(np.zeros((2, 3)), np.array([[0.0, 1.0], [2.0, 3.0]]))
    >>> m.predict(np.ones((3, 3)))
    array([[1., 2.],
           [1., 2.],
           [1., 2.]])
    """

    def __init__(self) -> None:
        pass

    def _fit(self, X: np.ndarray, A: np.ndarray) -> MeanProfile:
        self.mean_ = A.mean(axis=0)                              # (L,)
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        return np.tile(self.mean_, (len(X), 1))                  # (M, L)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.regressor_tags.poor_score = True                    # ignores X by design
        return tags


class RidgeProfile(BaseProfilePredictor):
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

    Examples
    --------
    >>> import numpy as np
    >>> X = np.arange(10.0)[:, None]
    >>> A = np.hstack([2 * X, -X + 1])                           # (10, 2), exactly linear
    >>> np.round(RidgeProfile(alpha=1e-9).fit(X, A).predict([[20.0]]), 6)
    array([[ 40., -19.]])
    """

    def __init__(self, alpha: float = 1.0) -> None:
        self.alpha = alpha

    def _fit(self, X: np.ndarray, A: np.ndarray) -> RidgeProfile:
        alpha = check_real_param("alpha", self.alpha, 0.0)
        self.scaler_ = StandardScaler().fit(X)
        self.ridge_ = Ridge(alpha=alpha).fit(self.scaler_.transform(X), A)
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        return self.ridge_.predict(self.scaler_.transform(X)).reshape(len(X), -1)   # (M, L)


class KnnProfile(BaseProfilePredictor):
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
        self.knn_ = KNeighborsRegressor(n_neighbors=self.n_neighbors_, weights=weights).fit(
            self.scaler_.transform(X), A)
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        return self.knn_.predict(self.scaler_.transform(X)).reshape(len(X), -1)     # (M, L)
