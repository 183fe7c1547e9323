"""Clusterers of acceleration profiles: scikit-learn estimators exposing ``labels_`` and ``centroids_``.

Every clusterer derives from :class:`ProfileClusterer`, which owns the public ``fit`` / ``predict``
(input validation, the ``n_clusters`` check, ``n_features_in_``, label ordering); subclasses write
``_fit(A) -> raw labels`` and, if their notion of distance is not Euclidean, ``_predict_raw(A)``.

Cluster labels are *ordered*: cluster 0 has the largest mean centroid acceleration, the last the
smallest (aggressive -> passive in the paper's vocabulary), so labels mean the same across folds
and runs. ``centroids_`` (K, L) are always the Euclidean member means in that order — the pipeline
takes its residuals against them — whatever the method's own centres (``cluster_centers_``) are.

Empty clusters: a method that ends with fewer non-empty clusters than ``n_clusters`` (a Gaussian
mixture component that owns no profile, an empty k-means cluster) is relabelled consecutively,
``n_clusters_`` is set to the number found and a ``UserWarning`` names the clusterer and K;
``predict`` only returns labels in ``range(n_clusters_)``.

This module needs scikit-learn only; the time-series clusterers (DTW, k-Shape, sktime) live in
:mod:`copacc.zoo.ts_clustering`.

Examples
--------
>>> import numpy as np
>>> A = np.vstack([np.zeros((5, 10)), np.ones((5, 10))])
>>> c = AgglomerativeClusterer(n_clusters=2).fit(A)
>>> c.labels_.tolist(), c.centroids_[:, 0].tolist()
([1, 1, 1, 1, 1, 0, 0, 0, 0, 0], [1.0, 0.0])
>>> KMeansClusterer(n_clusters=2, random_state=0).fit(A).predict(np.full((1, 10), 0.9)).tolist()
[0]
"""

from __future__ import annotations

import numbers
import warnings
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, ClusterMixin
from sklearn.cluster import AgglomerativeClustering, KMeans
from sklearn.decomposition import PCA
from sklearn.mixture import GaussianMixture
from sklearn.utils.validation import check_is_fitted, validate_data

__all__ = ["ProfileClusterer", "AgglomerativeClusterer", "KMeansClusterer", "GaussianMixtureClusterer", "order_clusters"]


def order_clusters(A: np.ndarray, labels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Relabel so that cluster 0 has the largest mean centroid value; return (labels, centroids K x L).

    Labels need not be consecutive: the K distinct values present become ``0 .. K-1``.

    Examples
    --------
    >>> A = np.array([[0.0, 0.0], [5.0, 5.0], [1.0, 1.0]])
    >>> lab, cents = order_clusters(A, np.array([7, 2, 7]))
    >>> lab.tolist(), cents.tolist()
    ([1, 0, 1], [[5.0, 5.0], [0.5, 0.5]])
    """
    ks = np.unique(labels)
    cents = np.stack([A[labels == k].mean(axis=0) for k in ks])
    order = np.argsort(-cents.mean(axis=1), kind="stable")
    remap = np.empty(len(ks), int)
    remap[order] = np.arange(len(ks))
    new = remap[np.searchsorted(ks, labels)]
    return new, cents[order]


class ProfileClusterer(ClusterMixin, BaseEstimator):
    """Base class of copacc's clusterers (see module docstring); not used directly.

    Subclasses implement ``_fit(A) -> raw labels (N,)`` on a validated float array ``A`` (N, L) with
    ``n_clusters`` already checked, and optionally ``_predict_raw(A) -> raw labels`` (the default is
    the nearest Euclidean centroid) and ``_after_fit(A)`` (to order method-specific centres). After
    ``fit`` the method's raw label ``r`` is ordered label ``_remap[r]`` (-1 for a raw cluster without
    members) and ordered label ``k`` is raw ``_unmap[k]``.
    """

    _tags: ClassVar[dict[str, Any]] = {"input": "profiles"}

    n_clusters: int

    # --- the template methods subclasses fill in
    def _fit(self, A: np.ndarray) -> np.ndarray:   # pragma: no cover - abstract
        raise NotImplementedError

    def _predict_raw(self, A: np.ndarray) -> np.ndarray:
        """Raw labels of the nearest (Euclidean) centroid; override for the method's own distance."""
        return self._unmap[self._nearest_centroid(A)]

    def _after_fit(self, A: np.ndarray) -> None:
        """Hook run at the end of ``fit``, once the order is known (e.g. to order method centres)."""

    # --- public API
    def fit(self, A: np.ndarray, y: None = None) -> ProfileClusterer:
        """Cluster profiles ``A`` (N, L); sets ``labels_``, ``centroids_``, ``n_clusters_``, ``n_features_in_``."""
        A = validate_data(self, A, dtype=np.float64)
        self._check_n_clusters(len(A))
        raw = np.asarray(self._fit(A)).astype(np.int64)
        if raw.shape != (len(A),) or raw.min() < 0:
            raise ValueError(f"{type(self).__name__}: the method returned labels of shape {raw.shape} with "
                             f"minimum {raw.min()}; expected one label >= 0 per profile ({len(A)})")
        ks = np.unique(raw)
        self.labels_, self.centroids_ = order_clusters(A, raw)
        self.n_clusters_ = len(self.centroids_)
        order = np.array([raw[self.labels_ == k][0] for k in range(self.n_clusters_)], dtype=np.int64)
        self._unmap = order                                     # ordered -> raw
        self._remap = np.full(max(int(ks.max()) + 1, self.n_clusters), -1, dtype=np.int64)
        self._remap[order] = np.arange(self.n_clusters_)        # raw -> ordered (-1: empty)
        if self.n_clusters_ < self.n_clusters:
            warnings.warn(f"{type(self).__name__}(n_clusters={self.n_clusters}) found only {self.n_clusters_} "
                          f"non-empty clusters; labels are 0..{self.n_clusters_ - 1} and n_clusters_ = "
                          f"{self.n_clusters_}", UserWarning, stacklevel=2)
        self._after_fit(A)
        return self

    def predict(self, A: np.ndarray) -> np.ndarray:
        """Ordered cluster label of each profile ``A`` (M, L), by the method's own assignment rule.

        A raw cluster that had no training members (see module docstring) is never returned: such
        profiles go to their nearest Euclidean centroid.
        """
        check_is_fitted(self, "centroids_")
        A = validate_data(self, A, dtype=np.float64, reset=False)
        raw = np.asarray(self._predict_raw(A)).astype(np.int64)
        out = np.full(len(A), -1, dtype=np.int64)
        known = (raw >= 0) & (raw < len(self._remap))
        out[known] = self._remap[raw[known]]
        if (out < 0).any():
            out[out < 0] = self._nearest_centroid(A[out < 0])
        return out

    # --- helpers
    def _nearest_centroid(self, A: np.ndarray) -> np.ndarray:
        d = ((A[:, None, :] - self.centroids_[None]) ** 2).sum(axis=2)   # (M, K)
        return d.argmin(axis=1)

    def _check_n_clusters(self, n: int) -> None:
        name = type(self).__name__
        if n < 2:
            raise ValueError(f"{name}: clustering needs at least 2 profiles, got n_samples = {n}")
        k = self.n_clusters
        if not isinstance(k, numbers.Integral) or isinstance(k, bool) or not 1 <= k <= n:
            raise ValueError(f"{name}: n_clusters = {k!r} is invalid: expected an integer with "
                             f"1 <= n_clusters <= number of profiles (n_samples = {n})")

    def _ordered(self, per_raw: np.ndarray) -> np.ndarray:
        """Rows of a per-raw-cluster array (e.g. a method's centres) in the ordered label order."""
        return np.asarray(per_raw)[self._unmap]


class AgglomerativeClusterer(ProfileClusterer):
    """Agglomerative clustering of L-point profiles (Euclidean distance, Ward linkage by default: the paper's).

    Backs the ``ward``, ``average`` and ``complete`` clusterer configs (one class, the linkage a parameter).

    ``predict`` assigns the nearest centroid (Euclidean).

    Parameters
    ----------
    n_clusters : int
        K.
    linkage : {"ward", "average", "complete", "single"}
        Linkage criterion (the paper: Ward's minimum variance).

    Examples
    --------
    >>> A = np.array([[0.0, 0.1], [0.1, 0.0], [3.0, 3.0], [3.1, 2.9], [3.0, 3.1]])
    >>> AgglomerativeClusterer(n_clusters=2, linkage="average").fit(A).labels_.tolist()
    [1, 1, 0, 0, 0]
    """


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {}

    def __init__(self, n_clusters: int = 3, linkage: str = "ward") -> None:
        self.n_clusters = n_clusters
        self.linkage = linkage

    def _fit(self, A: np.ndarray) -> np.ndarray:
        return AgglomerativeClustering(n_clusters=self.n_clusters, linkage=self.linkage).fit_predict(A)


#: the class's name before it was renamed (it always took ``linkage``): models logged under it still load
WardClusterer = AgglomerativeClusterer


class KMeansClusterer(ProfileClusterer):
    """k-means (Lloyd) on the L-point profiles, Euclidean distance, k-means++ initialisation.

    ``predict`` assigns the nearest k-means centre (``cluster_centers_``, ordered), which equals the
    nearest member mean once k-means has converged.

    Parameters
    ----------
    n_clusters : int
        K.
    n_init : int
        Number of k-means++ initialisations; the lowest inertia wins.
    random_state : int or None
        Seed of the initialisations.

    Attributes
    ----------
    cluster_centers_ : ndarray (K, L)
        k-means centres in the ordered label order.
    inertia_ : float
        Sum of squared distances to the closest centre.

    Examples
    --------
    >>> A = np.vstack([np.zeros((4, 3)), np.ones((4, 3))])
    >>> KMeansClusterer(n_clusters=2, random_state=0).fit(A).labels_.tolist()
    [1, 1, 1, 1, 0, 0, 0, 0]
    """


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"n_init": 2, "random_state": 0}

    def __init__(self, n_clusters: int = 3, n_init: int = 10, random_state: int | None = None) -> None:
        self.n_clusters = n_clusters
        self.n_init = n_init
        self.random_state = random_state

    def _fit(self, A: np.ndarray) -> np.ndarray:
        self._km = KMeans(n_clusters=self.n_clusters, n_init=self.n_init, random_state=self.random_state).fit(A)
        self.inertia_ = float(self._km.inertia_)
        return self._km.labels_

    def _after_fit(self, A: np.ndarray) -> None:
        self.cluster_centers_ = self._ordered(self._km.cluster_centers_)

    def _predict_raw(self, A: np.ndarray) -> np.ndarray:
        return self._km.predict(A)


class GaussianMixtureClusterer(ProfileClusterer):
    """Gaussian mixture on the first ``n_pca`` principal components of the profiles.

    The profiles are projected by PCA (fitted on the training profiles, independent of K, so BICs
    are comparable across K) to ``min(n_pca, N, L)`` dimensions and a scikit-learn
    :class:`~sklearn.mixture.GaussianMixture` with K components is fitted there. Labels (and
    ``predict``) are the posterior argmax, mapped to the ordered labels; ``predict_proba`` the
    posterior of the components that own training profiles, renormalised, in label order.

    Parameters
    ----------
    n_clusters : int
        K, the number of mixture components.
    n_pca : int
        Number of principal components kept (clipped to ``min(N, L)``).
    covariance_type : {"full", "tied", "diag", "spherical"}
        Covariance parametrisation of the components.
    n_init : int
        EM initialisations; the best likelihood wins.
    reg_covar : float
        Added to the covariance diagonals (in (m/s²)² of PCA scores).
    random_state : int or None
        Seed of the EM initialisations.

    Attributes
    ----------
    bic_ : float
        Bayesian information criterion of the fitted mixture on the training PCA scores (lower is
        better); the BIC of the mixture in PCA space, not of a density on the full profiles.
    cluster_centers_ : ndarray (K, L)
        Component means mapped back to profile space (ordered).
    means_ : ndarray (K, n_pca)
        Component means in PCA space (ordered).
    weights_ : ndarray (K,)
        Mixture weights (ordered).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> A = np.vstack([rng.normal(0, 0.1, (20, 6)), rng.normal(2, 0.1, (20, 6))])
    >>> g = GaussianMixtureClusterer(n_clusters=2, n_pca=2, random_state=0).fit(A)
    >>> np.bincount(g.labels_).tolist(), g.predict(A[:1]).tolist(), bool(g.bic(A) == g.bic_)
    ([20, 20], [1], True)
    """


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"n_init": 1, "random_state": 0}

    def __init__(self, n_clusters: int = 3, n_pca: int = 5, covariance_type: str = "full", n_init: int = 3,
                 reg_covar: float = 1e-6, random_state: int | None = None) -> None:
        self.n_clusters = n_clusters
        self.n_pca = n_pca
        self.covariance_type = covariance_type
        self.n_init = n_init
        self.reg_covar = reg_covar
        self.random_state = random_state

    def _fit(self, A: np.ndarray) -> np.ndarray:
        if not isinstance(self.n_pca, numbers.Integral) or isinstance(self.n_pca, bool) or self.n_pca < 1:
            raise ValueError(f"GaussianMixtureClusterer: n_pca = {self.n_pca!r} is invalid: expected an integer >= 1")
        self.n_pca_ = int(min(self.n_pca, *A.shape))
        self._pca = PCA(n_components=self.n_pca_, svd_solver="full").fit(A)
        Z = self._pca.transform(A)
        self._gm = GaussianMixture(n_components=self.n_clusters, covariance_type=self.covariance_type,
                                   n_init=self.n_init, reg_covar=self.reg_covar,
                                   random_state=self.random_state).fit(Z)
        self.bic_ = float(self._gm.bic(Z))
        return self._gm.predict(Z)

    def _after_fit(self, A: np.ndarray) -> None:
        self.means_ = self._ordered(self._gm.means_)
        self.cluster_centers_ = self._pca.inverse_transform(self.means_)
        self.weights_ = self._ordered(self._gm.weights_)

    def _posterior(self, A: np.ndarray) -> np.ndarray:
        """Posterior (M, n_clusters_) over the components with training members, in label order."""
        p = self._gm.predict_proba(self._pca.transform(A))[:, self._unmap]
        s = p.sum(axis=1, keepdims=True)
        return np.divide(p, s, out=np.full_like(p, 1.0 / p.shape[1]), where=s > 0)

    def _predict_raw(self, A: np.ndarray) -> np.ndarray:
        return self._unmap[self._posterior(A).argmax(axis=1)]

    def predict_proba(self, A: np.ndarray) -> np.ndarray:
        """Posterior cluster probabilities (M, n_clusters_) in the ordered label order."""
        check_is_fitted(self, "centroids_")
        A = validate_data(self, A, dtype=np.float64, reset=False)
        return self._posterior(A)

    def bic(self, A: np.ndarray) -> float:
        """BIC of the fitted mixture on profiles ``A`` (M, L), projected by the fitted PCA."""
        check_is_fitted(self, "centroids_")
        A = validate_data(self, A, dtype=np.float64, reset=False)
        return float(self._gm.bic(self._pca.transform(A)))
