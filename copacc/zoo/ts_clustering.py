"""Time-series clusterers of acceleration profiles: DTW / soft-DTW k-means, k-Shape (tslearn), sktime.

They follow the contract of :mod:`copacc.zoo.clustering` (they derive from its
:class:`~copacc.zoo.clustering.ProfileClusterer`): ordered ``labels_``, ``centroids_`` (K, L) =
the *Euclidean* member means (what the pipeline takes residuals against), the method's own centres
in ``cluster_centers_`` (K, L), and ``predict`` assigns with the method's own distance (DTW,
soft-DTW, shape-based distance, the sktime clusterer's ``predict``).

K selection: :func:`copacc.zoo.k_selection.silhouette_curve` scores every clusterer's labels with
the *Euclidean* silhouette, also for these methods — a DTW clustering is judged by a metric it did
not optimise.

Speed: tslearn's numba kernels are compiled at the first call of a process (about 5 s for DTW, 15 s
for k-Shape); afterwards see each class. tslearn's numba (OpenMP) threads and OpenBLAS's threads
compete on a small machine (k-Shape's eigendecompositions ran 100 times slower), so the tslearn
fits and predictions run with OpenBLAS limited to one thread.

Empty clusters: tslearn retries an initialisation that empties a cluster (up to 10 attempts); if no
attempt succeeds the fit raises a ``ValueError`` naming the clusterer and K. Clusterings with fewer
non-empty clusters than K (sktime's k-means with its default ``init_algorithm="random"`` does
this) are relabelled as described in :mod:`copacc.zoo.clustering`.

Examples
--------
>>> import numpy as np
>>> t = np.linspace(0, 1, 30)
>>> A = np.vstack([np.exp(-((t - c) / 0.1) ** 2) * h for c, h in [(0.3, 2), (0.35, 2), (0.3, 0.5), (0.35, 0.5)]])
>>> TslearnKMeansClusterer(n_clusters=2, random_state=0).fit(A).labels_.tolist()
[0, 0, 1, 1]
"""

from __future__ import annotations

import numbers
import warnings
from typing import Any, ClassVar

import numpy as np
from sklearn.base import clone
from sklearn.exceptions import ConvergenceWarning
from threadpoolctl import threadpool_limits

from copacc.zoo.clustering import ProfileClusterer

with warnings.catch_warnings():          # tslearn warns on import when h5py (HDF5 export) is missing
    warnings.filterwarnings("ignore", message=".*h5py.*")
    from tslearn.clustering import EmptyClusterError, KShape, TimeSeriesKMeans
    from tslearn.metrics import cdist_normalized_cc

__all__ = ["TslearnKMeansClusterer", "KShapeClusterer", "SktimeClusterer", "z_normalise", "default_sktime_clusterer"]


def _one_blas_thread() -> threadpool_limits:
    return threadpool_limits(limits=1, user_api="blas")


def _fit_tslearn(model: Any, X: np.ndarray, name: str, k: int) -> Any:
    """Fit a tslearn clusterer on (N, L, 1); a clear error if every initialisation emptied a cluster."""
    try:
        with _one_blas_thread(), warnings.catch_warnings():
            # tslearn >= 0.11 warns when every initialisation failed; the check below raises instead
            warnings.filterwarnings("ignore", message="All initializations", category=ConvergenceWarning)
            model.fit(X)
    except EmptyClusterError as e:          # raised by the final assignment (rare)
        raise ValueError(f"{name}(n_clusters={k}): a cluster became empty ({e}); choose a smaller K") from e
    # A failed fit, judged by public attributes only: tslearn 0.11 sets labels_ / cluster_centers_ to
    # None and inertia_ to inf; tslearn 0.10 leaves the last failed attempt's labels_, which then
    # have an empty cluster (tslearn raises EmptyClusterError only after assigning them).
    labels, centres = getattr(model, "labels_", None), getattr(model, "cluster_centers_", None)
    failed = labels is None or centres is None or not np.isfinite(getattr(model, "inertia_", np.inf))
    if failed or len(np.unique(labels)) < k or not np.isfinite(centres).all():
        raise ValueError(f"{name}(n_clusters={k}): every initialisation left a cluster empty "
                         f"(tslearn gave up after {max(model.n_init, 10)} attempts); choose a smaller K")
    return model


class TslearnKMeansClusterer(ProfileClusterer):
    """k-means under dynamic time warping (DBA barycentres) or soft-DTW (tslearn ``TimeSeriesKMeans``).

    DTW aligns the profiles in time before comparing them, so a family whose peak comes a little
    earlier or later stays together where Euclidean k-means may split it by timing. Cost: one DTW
    is O(L²) (with ``sakoe_chiba_radius`` r only the O(L·r) band is admissible); every k-means
    iteration computes N·K DTWs for the assignment and a barycentre per cluster (DBA: up to 30
    passes of N DTWs; soft-DTW: an L-BFGS optimisation with gradients of N soft-DTWs). On 107 × 100
    profiles at K = 3, on two cores after the one-off numba compilation: DTW ~1–1.5 s, soft-DTW
    ~3 s with the default radius 10 (~6 s unconstrained). DTW k-means usually converges in < 10
    iterations; soft-DTW's inertia keeps moving by more than tslearn's tolerance, so it always runs
    ``max_iter`` iterations (default 10: labels are stable by then).

    ``labels_`` and ``predict`` use the nearest barycentre under the chosen metric; ``centroids_``
    are still the Euclidean member means and K selection scores the labels with the Euclidean
    silhouette (see module docstring).

    Parameters
    ----------
    n_clusters : int
        K.
    metric : {"dtw", "softdtw"}
        DTW (hard minimum over alignments) or soft-DTW (a smoothed minimum with temperature gamma).
    max_iter : int
        Maximum k-means iterations (assignment + barycentre update).
    n_init : int
        k-means++ initialisations (under the metric); the lowest inertia wins.
    gamma : float
        Soft-DTW smoothing (> 0; used with ``metric="softdtw"`` only), on the scale of summed squared
        differences in (m/s²)²: small values approach DTW, large ones blur the alignment. tslearn
        assigns by the raw soft-DTW value (not the debiased soft-DTW divergence), whose entropy term
        favours some barycentres; the result is not monotone in gamma. On three well-separated
        synthetic families (tests/zoo/test_clustering.py) gamma = 0.1 or 0.3 found a partition of
        *lower* soft-DTW inertia that splits the high family and merges the two low ones (4 of 6
        seeds), 0.01 and 0.03 recovered the families in every seed; hence the default 0.01.
    sakoe_chiba_radius : int or None
        Sakoe–Chiba band: a time step may be matched at most this many samples away (None: no
        constraint). Limits pathological warping and reduces the cost; the default 10 is 10 % of
        L = 100 (the classic window). Unconstrained soft-DTW made a K = 2..8 silhouette selection
        take ~50 s instead of ~19 s.
    random_state : int or None
        Seed of the initialisations.

    Attributes
    ----------
    cluster_centers_ : ndarray (K, L)
        DBA / soft-DTW barycentres in the ordered label order.
    inertia_ : float
        Sum of (soft-)DTW distances to the closest barycentre (tslearn's definition).
    n_iter_ : int
        k-means iterations of the best initialisation.

    Examples
    --------
    >>> t = np.linspace(0, 1, 30)
    >>> A = np.vstack([np.exp(-((t - c) / 0.1) ** 2) * h for c, h in [(0.3, 2), (0.4, 2), (0.3, 0.5), (0.4, 0.5)]])
    >>> c = TslearnKMeansClusterer(n_clusters=2, metric="softdtw", max_iter=5, random_state=0).fit(A)
    >>> c.labels_.tolist(), c.predict(A[::-1]).tolist(), c.cluster_centers_.shape
    ([0, 0, 1, 1], [1, 1, 0, 0], (2, 30))
    """

    _tags: ClassVar[dict[str, Any]] = {"requires": "tslearn", "cost": "slow"}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"max_iter": 3, "random_state": 0}

    def __init__(self, n_clusters: int = 3, metric: str = "dtw", max_iter: int = 10, n_init: int = 1,
                 gamma: float = 0.01, sakoe_chiba_radius: int | None = 10, random_state: int | None = None) -> None:
        self.n_clusters = n_clusters
        self.metric = metric
        self.max_iter = max_iter
        self.n_init = n_init
        self.gamma = gamma
        self.sakoe_chiba_radius = sakoe_chiba_radius
        self.random_state = random_state

    def _metric_params(self) -> dict[str, Any]:
        name = type(self).__name__
        if self.metric not in ("dtw", "softdtw"):
            raise ValueError(f"{name}: metric = {self.metric!r} is invalid: expected 'dtw' or 'softdtw'")
        r = self.sakoe_chiba_radius
        if r is not None and (not isinstance(r, numbers.Integral) or isinstance(r, bool) or r < 0):
            raise ValueError(f"{name}: sakoe_chiba_radius = {r!r} is invalid: expected None or an integer >= 0")
        params: dict[str, Any] = {} if r is None else {"global_constraint": "sakoe_chiba", "sakoe_chiba_radius": int(r)}
        if self.metric == "softdtw":
            if not isinstance(self.gamma, numbers.Real) or not self.gamma > 0:
                raise ValueError(f"{name}: gamma = {self.gamma!r} is invalid: expected a float > 0 for soft-DTW")
            params["gamma"] = float(self.gamma)
        return params

    def _fit(self, A: np.ndarray) -> np.ndarray:
        model = TimeSeriesKMeans(n_clusters=self.n_clusters, metric=self.metric, max_iter=self.max_iter,
                                 n_init=self.n_init, metric_params=self._metric_params(),
                                 random_state=self.random_state)
        self._model = _fit_tslearn(model, A[:, :, None], type(self).__name__, self.n_clusters)
        self.inertia_ = float(model.inertia_)
        self.n_iter_ = int(model.n_iter_)
        return model.labels_

    def _after_fit(self, A: np.ndarray) -> None:
        self.cluster_centers_ = self._ordered(self._model.cluster_centers_[:, :, 0])

    def _predict_raw(self, A: np.ndarray) -> np.ndarray:
        with _one_blas_thread():
            return self._model.predict(A[:, :, None])


def z_normalise(A: np.ndarray, name: str = "KShapeClusterer") -> tuple[np.ndarray, np.ndarray]:
    """Each profile minus its mean, divided by its standard deviation; constant profiles become zeros.

    Returns the z-normalised profiles (N, L) and a mask (N,) of the constant (shapeless) ones.

    Examples
    --------
    >>> Z, flat = z_normalise(np.array([[1.0, 2.0, 3.0], [2.0, 2.0, 2.0]]))
    >>> Z.round(3).tolist(), flat.tolist()
    ([[-1.225, 0.0, 1.225], [0.0, 0.0, 0.0]], [False, True])
    """
    if A.shape[1] < 2:
        raise ValueError(f"{name}: z-normalised shapes need profiles of at least 2 samples, "
                         f"got n_features = {A.shape[1]}")
    sd = A.std(axis=1, keepdims=True)
    flat = sd[:, 0] <= 1e-12 * (1.0 + np.abs(A).max(axis=1))
    Z = (A - A.mean(axis=1, keepdims=True)) / np.where(flat[:, None], 1.0, sd)
    Z[flat] = 0.0
    return Z, flat


class KShapeClusterer(ProfileClusterer):
    """k-Shape (Paparrizos & Gravano 2015, tslearn ``KShape``): shape-based distance under time shifts.

    Every profile is **z-normalised** (own mean and standard deviation) before fitting and before
    ``predict``, so k-Shape groups profiles by *shape and timing only*: two bumps of different
    heights but the same shape are identical to it. On acceleration profiles whose families differ
    mainly in amplitude (aggressive vs. passive) it is therefore a poor fit; it is here as the
    shape-only contrast. The distance (SBD) is 1 - the maximum normalised cross-correlation over
    all time shifts (the shifted-out part is zero-padded, not wrapped round). ``centroids_`` are
    still the Euclidean member means of the *raw* profiles (what the pipeline needs); the
    z-normalised shape centroids are ``cluster_centers_``.

    Constant profiles have no shape (SBD 1 to every centroid): they go to the nearest Euclidean
    member mean of the shaped profiles, in ``fit`` and in ``predict``. ``predict`` computes the SBD
    itself, because tslearn 0.10's ``KShape.predict`` uses the *training* series' norms and reads
    past them when given more series than it was fitted on (fixed in tslearn 0.11; computing it
    here keeps both versions right).

    Cost: one iteration is K eigendecompositions of L × L plus N·K FFT cross-correlations; ~0.1 s
    at N = 107, L = 100, K = 3 (after a ~15 s one-off numba compilation). k-Shape often cycles
    instead of converging, so ``max_iter`` bounds the fit.

    Parameters
    ----------
    n_clusters : int
        K.
    max_iter : int
        Maximum iterations.
    n_init : int
        Random initialisations; the lowest inertia wins.
    random_state : int or None
        Seed of the initialisations.

    Examples
    --------
    >>> t = np.linspace(0, 1, 40)
    >>> A = np.vstack([np.exp(-((t - c) / w) ** 2) for c, w in [(0.3, 0.05), (0.35, 0.05), (0.5, 0.3), (0.55, 0.3)]])
    >>> c = KShapeClusterer(n_clusters=2, max_iter=10, random_state=0)

    Not run as a doctest (the first k-Shape fit of a process compiles for ~15 s):

    >>> c.fit(A).labels_.tolist()  # doctest: +SKIP
    [1, 1, 0, 0]
    """

    _tags: ClassVar[dict[str, Any]] = {"requires": "tslearn", "cost": "slow"}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"n_clusters": 2, "max_iter": 5, "random_state": 0}

    def __init__(self, n_clusters: int = 3, max_iter: int = 50, n_init: int = 1,
                 random_state: int | None = None) -> None:
        self.n_clusters = n_clusters
        self.max_iter = max_iter
        self.n_init = n_init
        self.random_state = random_state

    def _fit(self, A: np.ndarray) -> np.ndarray:
        name = type(self).__name__
        Z, flat = z_normalise(A, name)
        if flat.all():
            raise ValueError(f"{name}: all {len(A)} profiles are constant; there is no shape to cluster")
        if (~flat).sum() < self.n_clusters:
            raise ValueError(f"{name}(n_clusters={self.n_clusters}): only {(~flat).sum()} profiles are not constant")
        model = KShape(n_clusters=self.n_clusters, max_iter=self.max_iter, n_init=self.n_init,
                       random_state=self.random_state)
        self._model = _fit_tslearn(model, Z[~flat][:, :, None], name, self.n_clusters)
        self.inertia_ = float(model.inertia_)
        self.n_iter_ = int(model.n_iter_)
        raw = np.empty(len(A), dtype=np.int64)
        raw[~flat] = model.labels_
        if flat.any():
            ks = np.unique(model.labels_)
            means = np.stack([A[~flat][model.labels_ == k].mean(axis=0) for k in ks])
            raw[flat] = ks[((A[flat][:, None, :] - means[None]) ** 2).sum(axis=2).argmin(axis=1)]
        return raw

    def _after_fit(self, A: np.ndarray) -> None:
        self.cluster_centers_ = self._ordered(self._model.cluster_centers_[:, :, 0])

    def _predict_raw(self, A: np.ndarray) -> np.ndarray:
        Z, flat = z_normalise(A, type(self).__name__)
        Z3 = np.ascontiguousarray(Z[:, :, None])                        # (M, L, 1)
        C = np.array(self._model.cluster_centers_, dtype=np.float64)   # (K, L, 1), a writable copy
        with _one_blas_thread():
            sbd = 1.0 - cdist_normalized_cc(Z3, C, np.linalg.norm(Z3, axis=(1, 2)), np.linalg.norm(C, axis=(1, 2)),
                                            False)                      # (M, K)
        raw = sbd.argmin(axis=1)
        if flat.any():
            raw[flat] = self._unmap[self._nearest_centroid(A[flat])]
        return raw


def default_sktime_clusterer() -> Any:
    """sktime's ``TimeSeriesKMedoids`` with the DTW distance (PAM-free alternate k-medoids, 5 inits)."""
    from sktime.clustering.k_medoids import TimeSeriesKMedoids
    return TimeSeriesKMedoids(metric="dtw", n_init=5, max_iter=50)


class SktimeClusterer(ProfileClusterer):
    """Adapter for any sktime time-series clusterer with an ``n_clusters`` parameter.

    The wrapped ``clusterer`` (an unfitted sktime estimator) is cloned, given ``n_clusters`` (and
    ``random_state``, when set here and the clusterer has one) and fitted on the profiles as
    sktime's 3-D numpy layout (N, 1, L). ``labels_`` are its labels, ordered; ``predict`` its
    ``predict``, mapped to the ordered labels (a raw cluster without training members falls back
    to the nearest Euclidean centroid). Clusterers without ``n_clusters`` (DBSCAN) are refused.

    Parameters
    ----------
    clusterer : sktime clusterer or None
        Unfitted sktime clusterer; None: :func:`default_sktime_clusterer` (k-medoids under DTW; on
        107 × 100 profiles at K = 3 about 1 s after numba compilation).
    n_clusters : int
        K, set on the clone.
    random_state : int or None
        If not None, set on the clone (overriding the clusterer's own); the root seed reaches the
        default clusterer this way.

    Attributes
    ----------
    clusterer_ : sktime clusterer
        The fitted clone.

    Examples
    --------
    >>> A = np.vstack([np.zeros((4, 12)), np.ones((4, 12))]) + np.linspace(0, 0.1, 12)
    >>> SktimeClusterer(n_clusters=2, random_state=0).fit(A).labels_.tolist()
    [1, 1, 1, 1, 0, 0, 0, 0]
    """

    _tags: ClassVar[dict[str, Any]] = {"requires": "sktime", "cost": "slow"}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"random_state": 0}

    def __init__(self, clusterer: Any = None, n_clusters: int = 3, random_state: int | None = None) -> None:
        self.clusterer = clusterer
        self.n_clusters = n_clusters
        self.random_state = random_state

    def _fit(self, A: np.ndarray) -> np.ndarray:
        base = default_sktime_clusterer() if self.clusterer is None else self.clusterer
        est = base.clone() if hasattr(base, "clone") else clone(base)
        params = est.get_params(deep=False)
        if "n_clusters" not in params:
            raise ValueError(f"SktimeClusterer: {type(base).__name__} has no n_clusters parameter; only clusterers "
                             f"with a fixed number of clusters fit the pipeline")
        new = {"n_clusters": int(self.n_clusters)}
        if self.random_state is not None and "random_state" in params:
            new["random_state"] = self.random_state
        est.set_params(**new)
        X3 = A[:, None, :]
        est.fit(X3)
        self.clusterer_ = est
        lab = getattr(est, "labels_", None)
        return np.asarray(est.predict(X3) if lab is None else lab)

    def _predict_raw(self, A: np.ndarray) -> np.ndarray:
        return np.asarray(self.clusterer_.predict(A[:, None, :]))
