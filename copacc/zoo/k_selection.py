"""Choosing K, the number of acceleration-profile clusters.

:class:`SilhouetteStability` is the paper's rule (Section III): silhouette scores over a range of K,
"the first K where the gap to K+1 drops below a predefined stability threshold". Implemented as
written, with the gap signed: ``gap(K) = s(K) - s(K+1)`` and K is the first value in
``[k_min, k_max - 1]`` with ``gap(K) < threshold`` — the silhouette no longer falls by more than the
threshold when one more cluster is added. If no K qualifies, ``k_max`` is returned. With
``absolute=True`` the gap is ``|s(K) - s(K+1)|`` (the other reading of the wording).

What the rule does: it finds where the silhouette curve *stops falling* — a plateau detector, not
a maximum finder. On the default twin data the curve is highest at K = 2 (flying vs. accelerative)
and flat from K = 3 on, and the rule returns 3, the twin's number of intents. On well-separated
synthetic clusters whose silhouette *peaks* at the true K, the rule stops before the peak (a
rising curve has a negative drop): :class:`BestSilhouette` is the maximum finder.
:class:`BicSelection` takes the K with the lowest Bayesian information criterion of a likelihood
clusterer (a Gaussian mixture by default); :class:`GapStatistic` compares the within-cluster
dispersion with that of structureless reference data (Tibshirani, Walther & Hastie 2001), a
criterion that does not favour the coarsest split the way the silhouette does; :class:`FixedK`
fixes K.

Every selector is a scikit-learn estimator: ``fit(A (N, L)) -> self`` sets ``k_``, ``scores_``
(K -> score; empty for :class:`FixedK`) and ``n_features_in_``; ``select(A)`` is ``fit(A).k_``
(what the pipeline calls). Silhouettes are Euclidean for every clusterer, also DTW / k-Shape ones.

**Fleets.** The exact silhouette costs O(N²) time (every pair of profiles). With ``sample_size=n``
the two silhouette selectors cluster all N profiles but score each K's labels on the same n events,
drawn once without replacement (seed ``random_state``), each event's mean distances taken to the other
sampled events only (as scikit-learn's ``silhouette_score(sample_size=...)`` does): the scoring costs
O(n²) per K, whatever N. The clustering still sees all N — O(N²) for plain Ward, about O(N) for
``minibatch_ward``, the clusterer for fleets. The sampled mean silhouette estimates the whole one with
an error that shrinks as 1/sqrt(n); ``tests/zoo/test_k_selection.py`` checks that the sampled curve
selects the exact K and stays within 0.02 of the exact scores where both run.
``sample_size=None`` (the default, and the paper's) is exact.

Examples
--------
>>> stability_rule({2: 0.52, 3: 0.44, 4: 0.46, 5: 0.46}, threshold=0.05)
3
>>> stability_rule({2: 0.68, 3: 0.76, 4: 0.69}, threshold=0.05)   # rising curve: stops at once
2
>>> stability_rule({2: 0.9, 3: 0.7, 4: 0.5}, threshold=0.05)      # never stable: k_max
4
"""

from __future__ import annotations

import numbers
from typing import Any, ClassVar

import numpy as np
from sklearn.base import BaseEstimator, clone
from sklearn.metrics import silhouette_score
from sklearn.utils.validation import validate_data

from copacc.zoo._params import check_random_state_param
from copacc.zoo.clustering import AgglomerativeClusterer, GaussianMixtureClusterer

__all__ = ["KSelector", "SilhouetteStability", "BestSilhouette", "BicSelection", "GapStatistic", "FixedK",
           "stability_rule", "silhouette_curve", "silhouette_sample", "k_range", "within_dispersion"]


def stability_rule(scores: dict[int, float], threshold: float, absolute: bool = False) -> int:
    """The first K with ``s(K) - s(K+1) < threshold`` (``|...|`` if ``absolute``); else the largest K."""
    ks = sorted(scores)
    for k, k1 in zip(ks[:-1], ks[1:]):
        gap = scores[k] - scores[k1]
        if (abs(gap) if absolute else gap) < threshold:
            return k
    return ks[-1]


def k_range(n: int, k_min: int, k_max: int) -> range:
    """The Ks evaluated for N profiles: ``[k_min, min(k_max, N - 1)]``; clear errors if empty.

    Examples
    --------
    >>> list(k_range(5, 2, 8))
    [2, 3, 4]
    """
    ok = all(isinstance(k, numbers.Integral) and not isinstance(k, bool) for k in (k_min, k_max))
    if not ok or k_min < 2 or k_max <= k_min:
        raise ValueError(f"k_selection: need integers 2 <= k_min < k_max, got k_min={k_min!r}, k_max={k_max!r}")
    k_hi = min(k_max, n - 1)
    if k_hi < k_min:
        raise ValueError(f"k_selection: {n} profiles (n_samples = {n}) are too few for K in [{k_min}, {k_max}]")
    return range(k_min, k_hi + 1)


def silhouette_sample(n: int, sample_size: int | None, random_state: int | None) -> np.ndarray | None:
    """Indices of the events a sampled silhouette is scored on (sorted), or None for the exact one.

    ``sample_size`` None or >= ``n``: None (all events). Else ``sample_size`` distinct indices drawn
    uniformly with :func:`numpy.random.default_rng` (``random_state``).

    Examples
    --------
    >>> silhouette_sample(10, None, 0) is None, silhouette_sample(10, 20, 0) is None
    (True, True)
    >>> len(silhouette_sample(10_000, 500, 0)), len(set(silhouette_sample(10_000, 500, 0)))
    (500, 500)
    """
    check_random_state_param(random_state)
    if sample_size is None:
        return None
    if not (isinstance(sample_size, numbers.Integral) and not isinstance(sample_size, bool) and sample_size >= 2):
        raise ValueError(f"k_selection.sample_size = {sample_size!r} is invalid: expected None or an integer >= 2")
    if sample_size >= n:
        return None
    return np.sort(np.random.default_rng(random_state).choice(n, size=int(sample_size), replace=False))


def silhouette_curve(A: np.ndarray, k_min: int, k_max: int, clusterer: object | None = None,
                     sample_size: int | None = None, random_state: int | None = None) -> dict[int, float]:
    """Silhouette score of the clustering for each K in [k_min, min(k_max, N - 1)].

    The clusterer (default :class:`AgglomerativeClusterer`) is cloned with ``n_clusters=K``; the silhouette
    is always the Euclidean one on the profiles, whatever distance the clusterer uses (DTW, k-Shape).
    A clustering with a single non-empty cluster (among the scored events) scores -1. With
    ``sample_size`` (see :func:`silhouette_sample`), every K is clustered on all events and scored on
    the same ``sample_size`` of them.

    Examples
    --------
    >>> A = np.repeat([[0.0, 0.0], [5.0, 5.0]], 3, axis=0) + np.arange(6)[:, None] * 0.01
    >>> {k: round(v, 2) for k, v in silhouette_curve(A, 2, 3).items()}
    {2: 1.0, 3: 0.58}
    """
    A = np.asarray(A, float)                                     # (N, L)
    base = clusterer if clusterer is not None else AgglomerativeClusterer()
    ks = k_range(len(A), k_min, k_max)
    idx = silhouette_sample(len(A), sample_size, random_state)   # (n,) or None
    if idx is not None and len(idx) <= ks[-1]:
        raise ValueError(f"k_selection.sample_size = {sample_size} is invalid: the silhouette of K clusters needs "
                         f"more than K events; expected an integer > {ks[-1]} (the largest K evaluated)")
    scored = A if idx is None else A[idx]                        # (n, L)
    out = {}
    for k in ks:
        lab = clone(base).set_params(n_clusters=k).fit(A).labels_
        lab = lab if idx is None else lab[idx]
        out[k] = float(silhouette_score(scored, lab)) if len(np.unique(lab)) > 1 else -1.0
    return out


class KSelector(BaseEstimator):
    """Base class of the K selectors: owns ``fit`` (validation, ``n_features_in_``) and ``select``.

    Subclasses write ``_fit(A) -> (scores, K)`` on a validated float array ``A`` (N, L).
    """

    _tags: ClassVar[dict[str, Any]] = {"input": "profiles"}

    def _fit(self, A: np.ndarray) -> tuple[dict[int, float], int]:   # pragma: no cover - abstract
        raise NotImplementedError

    def fit(self, A: np.ndarray, y: None = None) -> KSelector:
        """Choose K for profiles ``A`` (N, L): sets ``k_``, ``scores_`` (K -> score), ``n_features_in_``."""
        A = validate_data(self, A, dtype=np.float64)
        scores, k = self._fit(A)
        self.scores_ = scores
        self.k_ = int(k)
        return self

    def select(self, A: np.ndarray) -> int:
        """Return K for profiles ``A`` (N, L) (= ``fit(A).k_``)."""
        return self.fit(A).k_


class SilhouetteStability(KSelector):
    """The paper's silhouette-stability rule (see module docstring).

    Parameters
    ----------
    k_min, k_max : int
        Range of K evaluated (inclusive).
    threshold : float
        Stability threshold on the silhouette gap.
    absolute : bool
        Use ``|s(K) - s(K+1)|`` instead of the signed drop.
    clusterer : estimator, optional
        Clusterer whose ``n_clusters`` is varied (default :class:`AgglomerativeClusterer`).
    sample_size : int, optional
        Score the silhouettes on this many events drawn once (None: all, exact; see the module docstring).
    random_state : int, optional
        Seed of that draw.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> A = np.repeat(np.eye(3) * 3, 10, axis=0) + 0.1 * rng.standard_normal((30, 3))
    >>> s = SilhouetteStability(k_max=5).fit(A)
    >>> s.k_, sorted(s.scores_)
    (2, [2, 3, 4, 5])
    """


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"k_max": 4}

    def __init__(self, k_min: int = 2, k_max: int = 8, threshold: float = 0.05, absolute: bool = False,
                 clusterer: object | None = None, sample_size: int | None = None,
                 random_state: int | None = None) -> None:
        self.k_min = k_min
        self.k_max = k_max
        self.threshold = threshold
        self.absolute = absolute
        self.clusterer = clusterer
        self.sample_size = sample_size
        self.random_state = random_state

    def _fit(self, A: np.ndarray) -> tuple[dict[int, float], int]:
        scores = silhouette_curve(A, self.k_min, self.k_max, self.clusterer, self.sample_size, self.random_state)
        return scores, stability_rule(scores, self.threshold, self.absolute)


class BestSilhouette(KSelector):
    """K with the highest silhouette score in [k_min, k_max] (ties: the smaller K).

    Parameters
    ----------
    k_min, k_max : int
        Range of K evaluated (inclusive).
    clusterer : estimator, optional
        Clusterer whose ``n_clusters`` is varied (default :class:`AgglomerativeClusterer`).
    sample_size : int, optional
        Score the silhouettes on this many events drawn once (None: all, exact; see the module docstring).
    random_state : int, optional
        Seed of that draw.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> A = np.repeat(np.eye(3) * 3, 10, axis=0) + 0.1 * rng.standard_normal((30, 3))
    >>> BestSilhouette(k_max=5).select(A)
    3
    """


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"k_max": 4}

    def __init__(self, k_min: int = 2, k_max: int = 8, clusterer: object | None = None,
                 sample_size: int | None = None, random_state: int | None = None) -> None:
        self.k_min = k_min
        self.k_max = k_max
        self.clusterer = clusterer
        self.sample_size = sample_size
        self.random_state = random_state

    def _fit(self, A: np.ndarray) -> tuple[dict[int, float], int]:
        scores = silhouette_curve(A, self.k_min, self.k_max, self.clusterer, self.sample_size, self.random_state)
        return scores, max(scores, key=lambda k: (scores[k], -k))


class BicSelection(KSelector):
    """K with the lowest BIC of a likelihood clusterer (default :class:`GaussianMixtureClusterer`).

    The clusterer is cloned with ``n_clusters=K`` for each K in [k_min, min(k_max, N - 1)] and
    fitted; it must set ``bic_`` (lower is better). ``scores_`` = {K: BIC}; ties go to the smaller K.
    With few profiles per cluster, full covariances can overfit (a split cluster's likelihood grows
    faster than the penalty): on 3 blobs of 15 points the default picks 4, with 30 points 3; a
    ``covariance_type="diag"`` mixture is the more robust choice for small N.

    Parameters
    ----------
    k_min, k_max : int
        Range of K evaluated (inclusive).
    clusterer : estimator, optional
        Clusterer with a ``bic_`` attribute after ``fit`` (default ``GaussianMixtureClusterer()``).
    random_state : int or None
        If not None, set on the clusterer's clones (when they have a ``random_state``): the seed of
        the default mixture's EM initialisations. None keeps the clusterer's own (the default
        mixture's is None: not reproducible).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> A = np.repeat(np.eye(3) * 3, 30, axis=0) + 0.1 * rng.standard_normal((90, 3))
    >>> BicSelection(k_max=4, random_state=0).select(A)
    3
    """


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"k_max": 4}

    needs_bic = True   # the pipeline (``selector_for``) hands it only clusterers with a ``bic``
    score_name = "bic"  # what ``scores_`` holds (logged as hybrid/train/bic_k<K>)

    def __init__(self, k_min: int = 2, k_max: int = 8, clusterer: object | None = None,
                 random_state: int | None = None) -> None:
        self.k_min = k_min
        self.k_max = k_max
        self.clusterer = clusterer
        self.random_state = random_state

    def _fit(self, A: np.ndarray) -> tuple[dict[int, float], int]:
        base = self.clusterer if self.clusterer is not None else GaussianMixtureClusterer()
        base = clone(base)
        if self.random_state is not None and "random_state" in base.get_params(deep=False):
            base.set_params(random_state=self.random_state)
        scores = {}
        for k in k_range(len(A), self.k_min, self.k_max):
            c = clone(base).set_params(n_clusters=k).fit(A)
            if not hasattr(c, "bic_"):
                raise ValueError(f"BicSelection: the clusterer {type(base).__name__} sets no bic_ after fit; BIC "
                                 f"selection needs a likelihood model such as GaussianMixtureClusterer")
            scores[k] = float(c.bic_)
        return scores, min(scores, key=lambda k: (scores[k], k))


def within_dispersion(A: np.ndarray, labels: np.ndarray) -> float:
    """Pooled within-cluster sum of squares ``W_k = Σ_r Σ_{i∈r} ||a_i − mean_r||²`` (Tibshirani et al.'s W_k).

    Examples
    --------
    >>> within_dispersion(np.array([[0.0], [2.0], [10.0], [12.0]]), np.array([0, 0, 1, 1]))
    4.0
    """
    return float(sum(((A[labels == r] - A[labels == r].mean(axis=0)) ** 2).sum() for r in np.unique(labels)))


class GapStatistic(KSelector):
    """The gap statistic (Tibshirani, Walther & Hastie 2001, J. R. Stat. Soc. B 63(2), 411-423).

    ``Gap(K) = mean_b log W*_Kb − log W_K``: how much tighter the K clusters of the profiles are than
    the K clusters of ``n_references`` uniform reference data sets drawn in the box aligned with the
    profiles' principal components (the paper's reference "b"). K is the smallest eligible K with
    ``Gap(K) >= Gap(K') − s_{K'}`` for the next eligible K' (K + 1 unless skipped),
    ``s = sd_b(log W*) · sqrt(1 + 1/B)`` (the paper's 1-SE rule); the largest eligible K if none
    qualifies. A K whose clustering of the profiles leaves a cluster with fewer than
    ``min_cluster_size`` members is not eligible (the classifier and the decoder need members; a K
    the pipeline cannot use is no answer). ``scores_`` = {K: Gap(K)},
    ``gap_se_`` = {K: s_K}.

    Parameters
    ----------
    k_min, k_max : int
        Range of K evaluated (inclusive).
    n_references : int
        Reference data sets B (>= 2).
    min_cluster_size : int
        Smallest cluster a chosen K may leave (>= 1).
    clusterer : estimator, optional
        Clusterer whose ``n_clusters`` is varied (default :class:`AgglomerativeClusterer`), on profiles and references.
    random_state : int or None
        Seed of the reference draws.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> A = np.repeat(np.eye(3) * 3, 10, axis=0) + 0.1 * rng.standard_normal((30, 3))
    >>> GapStatistic(k_max=5, random_state=0).select(A)
    3
    """


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"k_max": 4, "n_references": 3, "min_cluster_size": 1, "random_state": 0}

    def __init__(self, k_min: int = 2, k_max: int = 8, n_references: int = 20, min_cluster_size: int = 5,
                 clusterer: object | None = None, random_state: int | None = None) -> None:
        self.k_min = k_min
        self.k_max = k_max
        self.n_references = n_references
        self.min_cluster_size = min_cluster_size
        self.clusterer = clusterer
        self.random_state = random_state

    def _fit(self, A: np.ndarray) -> tuple[dict[int, float], int]:
        for name, lo in (("n_references", 2), ("min_cluster_size", 1)):
            v = getattr(self, name)
            if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < lo:
                raise ValueError(f"k_selection.{name} = {v!r} is invalid: expected an integer >= {lo}")
        ks = list(k_range(len(A), self.k_min, self.k_max))
        base = self.clusterer if self.clusterer is not None else AgglomerativeClusterer()
        rng = np.random.default_rng(self.random_state)
        mean = A.mean(axis=0)
        _, _, Vt = np.linalg.svd(A - mean, full_matrices=False)     # Vt (r, L): principal axes
        proj = (A - mean) @ Vt.T                                     # (N, r)
        lo, hi = proj.min(axis=0), proj.max(axis=0)
        refs = [rng.uniform(lo, hi, size=proj.shape) @ Vt + mean for _ in range(self.n_references)]  # B × (N, L)
        gap, se, smallest = {}, {}, {}
        for k in ks:
            lab = clone(base).set_params(n_clusters=k).fit(A).labels_
            smallest[k] = int(np.bincount(lab, minlength=k).min())
            log_w = np.log(max(within_dispersion(A, lab), 1e-300))
            log_ref = np.array([np.log(max(within_dispersion(R, clone(base).set_params(n_clusters=k).fit(R).labels_),
                                           1e-300)) for R in refs])
            gap[k] = float(log_ref.mean() - log_w)
            se[k] = float(log_ref.std() * np.sqrt(1.0 + 1.0 / self.n_references))
        self.gap_se_ = se
        self.min_sizes_ = smallest
        ok = [k for k in ks if smallest[k] >= self.min_cluster_size]
        if not ok:
            raise ValueError(f"k_selection (gap statistic): every K in [{ks[0]}, {ks[-1]}] leaves a cluster smaller "
                             f"than min_cluster_size = {self.min_cluster_size} (smallest sizes {smallest})")
        for k, k1 in zip(ok[:-1], ok[1:]):
            if gap[k] >= gap[k1] - se[k1]:
                return gap, k
        return gap, ok[-1]


class FixedK(KSelector):
    """A fixed number of clusters (``scores_`` is empty).

    Parameters
    ----------
    k : int
        K; must satisfy 2 <= k <= N at fit time.

    Examples
    --------
    >>> FixedK(3).select(np.zeros((10, 4)))
    3
    """


    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"k": 2}

    def __init__(self, k: int = 3) -> None:
        self.k = k

    def _fit(self, A: np.ndarray) -> tuple[dict[int, float], int]:
        n = len(A)
        if not isinstance(self.k, numbers.Integral) or isinstance(self.k, bool) or not 2 <= self.k <= n:
            raise ValueError(f"k_selection.k = {self.k!r} is invalid: expected an integer with 2 <= k <= number of "
                             f"profiles (n_samples = {n})")
        return {}, self.k
