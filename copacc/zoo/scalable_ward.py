"""Ward clustering of a pooled fleet: mini-batch k-means leaves, then weighted Ward on the leaves.

Plain Ward (Ward 1963; :class:`~copacc.zoo.clustering.AgglomerativeClusterer`) stores the condensed
distance matrix of all N profiles, ``8 N (N - 1) / 2`` bytes: 0.4 GB at N = 10⁴, 40 GB at 10⁵,
4 TB at 10⁶. :class:`MiniBatchWardClusterer` keeps Ward's objective but agglomerates *leaves* instead
of single profiles:

1. **leaves**: mini-batch k-means (Sculley 2010; scikit-learn's
   :class:`~sklearn.cluster.MiniBatchKMeans`) quantises the N profiles to ``n_leaves`` = m centres;
   each profile belongs to the leaf of its nearest final centre. A leaf is then described by the exact
   mean ``c`` of its members and their count ``n`` (empty leaves are dropped);
2. **weighted Ward** on the m leaves: agglomerate with the merge cost of Ward's minimum-variance
   criterion between groups of ``n_a`` and ``n_b`` profiles,
   ``ΔESS(a, b) = n_a n_b / (n_a + n_b) ||c_a - c_b||²`` (the increase of the within-cluster sum of
   squares), updated after each merge by the Lance–Williams recurrence (Lance & Williams 1967) and
   ordered by the nearest-neighbour-chain algorithm (Murtagh & Contreras 2012; Müllner 2011), which is
   exact for Ward because its criterion is *reducible*;
3. the tree is cut at ``n_clusters`` (the last ``n_clusters - 1`` merges undone) and every profile
   takes its leaf's cluster. Labels are ordered as for every :class:`ProfileClusterer` (cluster 0 the
   largest mean centroid) and ``centroids_`` are the member means of the profiles.

Because ΔESS depends on a group's size and mean only, step 2 is *exactly* Ward's agglomeration started
from the k-means partition instead of from singletons: the only approximation is that a leaf is never
split. When ``N <= n_leaves`` there is no k-means step — each profile is its own leaf (weight 1) —
and the result is plain Ward's (the same tree, up to the order of exactly tied merges).

Cost: memory ``O(N L + m²)`` (the profiles, plus one m × m matrix of merge costs: 8 MB at m = 1000,
0.8 GB at m = 10⁴), time ``O(N m L · epochs)`` for the k-means and its final labelling pass plus
``O(m²)`` for the linkage. The linkage is written here in NumPy because scipy's
:func:`~scipy.cluster.hierarchy.linkage` (the same NN-chain) has no weights: every observation starts
with size 1, so the only exact scipy route is to repeat each leaf centre ``n`` times, which is the N² matrix
again. :func:`weighted_ward_linkage` returns a scipy-format linkage matrix (heights in scipy's convention,
``sqrt(2 ΔESS)``), so it can be compared with, cut or drawn by :mod:`scipy.cluster.hierarchy`.

Why not BIRCH (Zhang, Ramakrishnan & Livny 1996; :class:`sklearn.cluster.Birch`), the other classic
summarise-then-agglomerate scheme: its number of leaves (sub-clusters) follows from a distance
``threshold`` in m/s² that has to be tuned to the data and to L = 100 dimensions, so the O(m²) second
stage is not bounded in advance; its CF-tree depends on the order of the profiles; scikit-learn's
implementation inserts the profiles one by one in a Python loop (~1000 times slower per profile than a
BLAS-vectorised k-means step here) and runs its final agglomeration on the sub-cluster centres
*without* their counts, which is not Ward on the profiles. Mini-batch k-means fixes m, is vectorised,
minimises the same sum of squares that Ward greedily grows, and its leaves' exact counts and means make
step 2 exact.

References
----------
Ward, J. H. (1963). Hierarchical grouping to optimize an objective function. *JASA* 58, 236–244.
Lance, G. N. & Williams, W. T. (1967). A general theory of classificatory sorting strategies.
*The Computer Journal* 9, 373–380.
Zhang, T., Ramakrishnan, R. & Livny, M. (1996). BIRCH: an efficient data clustering method for very
large databases. *SIGMOD '96*, 103–114.
Sculley, D. (2010). Web-scale k-means clustering. *WWW '10*, 1177–1178.
Müllner, D. (2011). Modern hierarchical, agglomerative clustering algorithms. arXiv:1109.2378.
Murtagh, F. & Contreras, P. (2012). Algorithms for hierarchical clustering: an overview.
*WIREs Data Mining and Knowledge Discovery* 2, 86–97.

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> A = np.vstack([rng.normal(m, 0.1, (300, 4)) for m in (0.0, 1.0, 2.0)])
>>> c = MiniBatchWardClusterer(n_clusters=3, n_leaves=50, random_state=0).fit(A)
>>> np.bincount(c.labels_).tolist(), c.n_leaves_, c.centroids_[:, 0].round(1).tolist()
([300, 300, 300], 50, [2.0, 1.0, -0.0])
"""

from __future__ import annotations

import numbers
from typing import Any, ClassVar

import numpy as np

from copacc.zoo.clustering import ProfileClusterer

__all__ = ["MiniBatchWardClusterer", "weighted_ward_linkage", "cut_linkage", "leaf_means"]


def _check_int(name: str, value: object, lo: int) -> int:
    if not isinstance(value, numbers.Integral) or isinstance(value, bool) or value < lo:
        raise ValueError(f"MiniBatchWardClusterer: {name} = {value!r} is invalid: expected an integer >= {lo}")
    return int(value)


def _nn_chain(D: np.ndarray, size: np.ndarray) -> np.ndarray:
    """Nearest-neighbour-chain agglomeration of Ward on squared heights ``D`` (m, m; overwritten).

    ``D[a, b] = 2 n_a n_b / (n_a + n_b) ||c_a - c_b||²`` (the diagonal is never read); ``size`` (m,)
    the weights. Returns the m - 1 merges ``(a, b, squared height)`` in the order found (not sorted):
    ``a`` and ``b`` are the leaf slots that represent the two clusters (the merged cluster keeps slot
    ``b``). Merged-away slots are masked by an infinite penalty instead of overwriting their row and
    column (one strided column write per merge, not three).
    """
    m = len(D)
    size = size.astype(np.float64).copy()
    pen = np.zeros(m)                              # +inf on the slots merged away
    out = np.empty((m - 1, 3))
    chain: list[int] = []
    first = 0
    for i in range(m - 1):
        if not chain:
            while pen[first] != 0:
                first += 1
            chain.append(first)
        while True:
            a = chain[-1]
            row = D[a] + pen
            row[a] = np.inf
            b = int(np.argmin(row))
            if len(chain) > 1:
                prev = chain[-2]
                if row[prev] <= row[b]:             # ties go back down the chain: no cycles
                    b = prev
                if b == prev:
                    break
            chain.append(b)
        chain.pop()
        chain.pop()
        h2 = D[a, b]
        out[i] = a, b, h2
        na, nb = size[a], size[b]
        # Lance-Williams for Ward: d(k, a+b) = ((na+nk) d(k,a) + (nb+nk) d(k,b) - nk d(a,b)) / (na+nb+nk)
        new = ((na + size) * D[a] + (nb + size) * D[b] - size * h2) / (na + nb + size)
        D[b, :] = new
        D[:, b] = new
        pen[a] = np.inf
        size[b] = na + nb
    return out


def weighted_ward_linkage(X: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Ward linkage of points ``X`` (m, L) of weights ``weights`` (m,), in scipy's linkage format.

    A point of weight ``w`` counts as ``w`` coincident observations: the tree is scipy's
    ``linkage(np.repeat(X, w, axis=0), method="ward")`` without its zero-height merges of the
    duplicates (see module docstring). Memory ``O(m²)``: the m × m matrix of merge costs (8 m² bytes)
    and, while it is built, scipy's condensed distances and one m × m temporary (about 3 × 8 m² at the peak).

    Parameters
    ----------
    X : ndarray of shape (m, L)
        Points (e.g. leaf centres).
    weights : ndarray of shape (m,), optional
        Positive weights (group sizes; need not be integers); default 1.

    Returns
    -------
    Z : ndarray of shape (m - 1, 4)
        Row ``i`` merges clusters ``Z[i, 0] < Z[i, 1]`` (ids < m are points, ``m + j`` the cluster of row
        ``j``) at height ``Z[i, 2] = sqrt(2 n_a n_b / (n_a + n_b)) ||c_a - c_b||`` into a cluster of total
        weight ``Z[i, 3]``; rows in non-decreasing height.

    Examples
    --------
    >>> Z = weighted_ward_linkage(np.array([[0.0], [1.0], [10.0]]), np.array([1, 3, 1]))
    >>> Z.round(3).tolist()
    [[0.0, 1.0, 1.225, 4.0], [2.0, 3.0, 11.7, 5.0]]
    """
    from scipy.spatial.distance import pdist, squareform

    X = np.asarray(X, dtype=np.float64)
    m = len(X)
    w = np.ones(m) if weights is None else np.asarray(weights, dtype=np.float64)
    if X.ndim != 2 or m < 2 or w.shape != (m,) or not np.all(np.isfinite(w)) or (w <= 0).any():
        raise ValueError(f"weighted_ward_linkage: need X (m >= 2, L) and m positive weights, got X {X.shape}, "
                         f"weights {w.shape} (min {w.min() if w.size else None})")
    D = squareform(pdist(X, "sqeuclidean"))
    inv = 1.0 / w
    D /= inv[:, None] + inv[None, :]                 # 2 n_a n_b / (n_a + n_b) = 2 / (1/n_a + 1/n_b)
    D *= 2.0
    merges = _nn_chain(D, w)
    # sorted by height, NN-chain's merges are the greedy (stored-matrix) algorithm's; union-find gives ids
    order = np.argsort(merges[:, 2], kind="stable")
    parent = np.arange(m)
    cid = np.arange(m)              # leaf slot's root -> current cluster id (kept at the union-find root)
    weight = np.concatenate([w, np.zeros(m - 1)])
    Z = np.empty((m - 1, 4))

    def find(x: int) -> int:
        root = x
        while parent[root] != root:
            root = parent[root]
        while parent[x] != root:            # path compression
            parent[x], x = root, parent[x]
        return root

    for j, i in enumerate(order):
        ra, rb = find(int(merges[i, 0])), find(int(merges[i, 1]))
        ia, ib = sorted((int(cid[ra]), int(cid[rb])))
        new = m + j
        weight[new] = weight[ia] + weight[ib]
        Z[j] = ia, ib, np.sqrt(max(merges[i, 2], 0.0)), weight[new]
        parent[rb] = ra
        cid[ra] = new
    return Z


def cut_linkage(Z: np.ndarray, n_clusters: int) -> np.ndarray:
    """Labels (m,) in ``0 .. n_clusters - 1`` of the m points of linkage ``Z`` cut into ``n_clusters``.

    The first ``m - n_clusters`` merges are applied (the tree cut below its last ``n_clusters - 1``
    merges); clusters are numbered by their smallest point.

    Examples
    --------
    >>> Z = weighted_ward_linkage(np.array([[0.0], [1.0], [10.0], [11.0]]))
    >>> cut_linkage(Z, 2).tolist(), cut_linkage(Z, 4).tolist()
    ([0, 0, 1, 1], [0, 1, 2, 3])
    """
    m = len(Z) + 1
    if not 1 <= n_clusters <= m:
        raise ValueError(f"cut_linkage: n_clusters = {n_clusters!r} is invalid for {m} points")
    parent = np.arange(2 * m - 1)
    for j in range(m - n_clusters):
        a, b = int(Z[j, 0]), int(Z[j, 1])
        parent[a] = parent[b] = m + j
    # resolve each point's top cluster (ids only grow along a path)
    top = parent.copy()
    while True:
        nxt = top[top]
        if np.array_equal(nxt, top):
            break
        top = nxt
    _, first, inverse = np.unique(top[:m], return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))          # numbered in the order of their first point
    return rank[inverse]


def leaf_means(A: np.ndarray, leaf: np.ndarray, n_leaves: int) -> tuple[np.ndarray, np.ndarray]:
    """Member means (n_leaves, L) and counts (n_leaves,) of ``A`` (N, L) grouped by ``leaf`` (N,).

    One sparse (n_leaves × N) product, O(N L); an empty leaf has mean 0 and count 0.

    Examples
    --------
    >>> c, n = leaf_means(np.array([[1.0], [3.0], [5.0]]), np.array([0, 0, 2]), 3)
    >>> c.ravel().tolist(), n.tolist()
    ([2.0, 0.0, 5.0], [2, 0, 1])
    """
    from scipy.sparse import csr_matrix

    N = len(A)
    S = csr_matrix((np.ones(N), (leaf, np.arange(N))), shape=(n_leaves, N))
    counts = np.bincount(leaf, minlength=n_leaves)
    sums = np.asarray(S @ A)
    return sums / np.maximum(counts, 1)[:, None], counts


class MiniBatchWardClusterer(ProfileClusterer):
    """Ward clustering that scales to 10⁶ profiles: mini-batch k-means leaves + weighted Ward on them.

    See the module docstring for the algorithm, its exactness and its cost. ``predict`` assigns the
    nearest centroid (Euclidean), as :class:`~copacc.zoo.clustering.AgglomerativeClusterer` does.

    Parameters
    ----------
    n_clusters : int
        K.
    n_leaves : int
        m, the number of mini-batch k-means leaves (>= 2). With ``N <= n_leaves`` profiles each profile
        is a leaf and the result is plain Ward's. The linkage holds an m × m matrix (8 m² bytes).
    batch_size : int
        Profiles per mini-batch step of the k-means (>= 1; a few times ``n_leaves`` keeps every leaf
        updated in most steps).
    max_iter : int
        Upper bound on the k-means passes over the data (>= 1; its early stopping usually ends sooner).
    random_state : int or None
        Seed of the k-means (initialisation and batches); unused when ``N <= n_leaves``.

    Attributes
    ----------
    n_leaves_ : int
        Number of non-empty leaves agglomerated (``N`` when each profile is its own leaf).
    exact_ : bool
        True when each profile was its own leaf (plain Ward).
    leaf_centers_ : ndarray of shape (n_leaves_, L)
        Member mean of each leaf (m/s²).
    leaf_counts_ : ndarray of shape (n_leaves_,)
        Number of profiles of each leaf.
    leaf_labels_ : ndarray of shape (n_leaves_,)
        Ordered cluster label of each leaf.
    linkage_ : ndarray of shape (n_leaves_ - 1, 4)
        The weighted Ward tree over the leaves, scipy's format (see :func:`weighted_ward_linkage`).
    n_iter_, n_steps_ : int
        Passes over the profiles and mini-batch steps the k-means took (0 when ``exact_``).

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> A = np.vstack([np.zeros((40, 3)), np.ones((40, 3))]) + 0.05 * rng.standard_normal((80, 3))
    >>> c = MiniBatchWardClusterer(n_clusters=2, n_leaves=10, random_state=0).fit(A)
    >>> c.exact_, c.n_leaves_, int(c.leaf_counts_.sum()), c.predict(np.full((1, 3), 0.9)).tolist()
    (False, 10, 80, [0])
    >>> MiniBatchWardClusterer(n_clusters=2).fit(A).exact_       # N = 80 <= n_leaves = 1000: plain Ward
    True
    """

    _tags: ClassVar[dict[str, Any]] = {"input": "profiles", "cost": "fast"}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests: few leaves, so both paths run."""
        return {"n_leaves": 20, "batch_size": 64, "random_state": 0}

    def __init__(self, n_clusters: int = 3, n_leaves: int = 1000, batch_size: int = 4096, max_iter: int = 20,
                 random_state: int | None = None) -> None:
        self.n_clusters = n_clusters
        self.n_leaves = n_leaves
        self.batch_size = batch_size
        self.max_iter = max_iter
        self.random_state = random_state

    def _leaves(self, A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(leaf of each profile (N,), leaf means (m, L), leaf counts (m,)), empty leaves dropped."""
        m = _check_int("n_leaves", self.n_leaves, 2)
        batch = _check_int("batch_size", self.batch_size, 1)
        epochs = _check_int("max_iter", self.max_iter, 1)
        N = len(A)
        if N <= m:
            self.exact_ = True
            self.n_iter_ = self.n_steps_ = 0
            return np.arange(N), A.copy(), np.ones(N, dtype=np.int64)
        if self.n_clusters > m:
            raise ValueError(f"MiniBatchWardClusterer: n_clusters = {self.n_clusters} is invalid with "
                             f"n_leaves = {m}: expected n_clusters <= n_leaves")
        from sklearn.cluster import MiniBatchKMeans
        self.exact_ = False
        km = MiniBatchKMeans(n_clusters=m, batch_size=batch, max_iter=epochs, n_init=1,
                             random_state=self.random_state).fit(A)
        self.n_iter_, self.n_steps_ = int(km.n_iter_), int(km.n_steps_)
        leaf = np.asarray(km.labels_, dtype=np.int64)
        centers, counts = leaf_means(A, leaf, m)
        keep = counts > 0
        renum = np.cumsum(keep) - 1
        return renum[leaf], centers[keep], counts[keep]

    def _fit(self, A: np.ndarray) -> np.ndarray:
        leaf, centers, counts = self._leaves(A)
        self.n_leaves_ = len(centers)
        self.leaf_centers_ = centers
        self.leaf_counts_ = counts
        self.linkage_ = weighted_ward_linkage(centers, counts)
        # more clusters than non-empty leaves: the base class relabels and warns
        self._leaf_raw = cut_linkage(self.linkage_, min(self.n_clusters, self.n_leaves_))
        return self._leaf_raw[leaf]

    def _after_fit(self, A: np.ndarray) -> None:
        self.leaf_labels_ = self._remap[self._leaf_raw]

    def _predict_raw(self, A: np.ndarray) -> np.ndarray:
        """Nearest centroid, one centroid at a time: O(M L) memory, not the base class's O(M K L)."""
        d = np.empty((len(A), len(self.centroids_)))
        for k, c in enumerate(self.centroids_):
            d[:, k] = ((A - c) ** 2).sum(axis=1)
        return self._unmap[d.argmin(axis=1)]
