"""MiniBatchWardClusterer and its weighted Ward linkage: known answers, plain Ward when N <= n_leaves,
scipy's Ward on duplicated points, the leaf bookkeeping, determinism, agreement with Ward on
overlapping families, bad arguments."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.cluster.hierarchy import cut_tree, linkage
from sklearn.base import clone
from sklearn.metrics import adjusted_rand_score

from copacc.zoo.clustering import AgglomerativeClusterer
from copacc.zoo.registry import get
from copacc.zoo.scalable_ward import MiniBatchWardClusterer, cut_linkage, leaf_means, weighted_ward_linkage
from tests.helpers import TAU, L, families


def same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether labelings ``a`` and ``b`` split the points the same way (whatever the label names)."""
    pairs = np.unique(np.stack([a, b]), axis=1).shape[1]
    return pairs == len(np.unique(a)) == len(np.unique(b))


def overlapping(n: int = 400, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Twin-like profiles: the three bump families of tests.helpers with 4x their noise, amplitudes
    spread over ±30 % and peak times over ±0.06, so the families touch and Ward's cut is not obvious."""
    rng = np.random.default_rng(seed)
    A, y = [], []
    for k, (amp, tp) in enumerate([(2.0, 0.25), (1.0, 0.15), (0.3, 0.5)]):
        a = amp * rng.uniform(0.7, 1.3, (n, 1))
        t = tp + 0.06 * rng.standard_normal((n, 1)).clip(-2, 2)
        A.append(a * (TAU / t) * np.exp(1 - TAU / t) + 0.2 * rng.standard_normal((n, L)))
        y.append(np.full(n, k))
    return np.vstack(A), np.concatenate(y)


# --- known answers -------------------------------------------------------------------------------
@pytest.mark.parametrize("n_leaves", [30, 1000], ids=["leaves", "exact"])
def test_recovers_well_separated_families_perfectly_with_ordered_labels(n_leaves: int) -> None:
    A, fam = families(n=100)
    c = MiniBatchWardClusterer(n_clusters=3, n_leaves=n_leaves, random_state=0).fit(A)
    assert c.exact_ == (n_leaves >= len(A))
    assert adjusted_rand_score(fam, c.labels_) == 1.0
    np.testing.assert_array_equal(c.labels_, fam)               # family k (k-th largest mean) is label k
    np.testing.assert_allclose(c.centroids_, np.stack([A[fam == k].mean(axis=0) for k in range(3)]))
    A_new, fam_new = families(n=30, seed=7)
    np.testing.assert_array_equal(c.predict(A_new), fam_new)


def test_two_points_and_a_far_one_known_tree() -> None:
    # weights 1 and 3 at 0 and 1: height sqrt(2 * 1 * 3 / 4) * 1; then 4 points at mean 0.75 against 1 at 10
    Z = weighted_ward_linkage(np.array([[0.0], [1.0], [10.0]]), np.array([1.0, 3.0, 1.0]))
    np.testing.assert_allclose(Z, [[0, 1, np.sqrt(1.5), 4], [2, 3, np.sqrt(2 * 4 / 5) * 9.25, 5]])
    assert cut_linkage(Z, 2).tolist() == [0, 0, 1] and cut_linkage(Z, 1).tolist() == [0, 0, 0]


# --- plain Ward when each profile is a leaf --------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_equals_plain_ward_when_n_is_at_most_n_leaves(seed: int) -> None:
    rng = np.random.default_rng(seed)
    A = np.vstack([families(n=40, seed=seed)[0], rng.normal(0.5, 0.4, (80, L))])     # structure + no structure
    np.testing.assert_allclose(weighted_ward_linkage(A), linkage(A, method="ward"), rtol=1e-10, atol=1e-12)
    for k in (2, 3, 5, 8, 20):
        ward = AgglomerativeClusterer(n_clusters=k).fit(A)
        c = MiniBatchWardClusterer(n_clusters=k, n_leaves=len(A)).fit(A)
        assert c.exact_ and c.n_leaves_ == len(A)
        np.testing.assert_array_equal(c.labels_, ward.labels_)
        np.testing.assert_allclose(c.centroids_, ward.centroids_)


# --- weighted Ward is Ward on the repeated points ------------------------------------------------
def test_weighted_ward_equals_scipy_ward_on_duplicated_points() -> None:
    rng = np.random.default_rng(3)
    X = rng.normal(size=(40, 5))
    w = rng.integers(1, 6, size=40)                       # point i appears w[i] times
    rep = np.repeat(X, w, axis=0)
    Zs = linkage(rep, method="ward")
    zero = Zs[:, 2] == 0.0                                # the duplicates merge first, at height 0
    assert zero.sum() == w.sum() - len(X)
    Z = weighted_ward_linkage(X, w)
    np.testing.assert_allclose(Z[:, 2], Zs[~zero, 2], rtol=1e-10)
    np.testing.assert_array_equal(Z[:, 3], Zs[~zero, 3])
    # the total merge cost is the total sum of squares about the grand mean (Ward's identity)
    assert np.sum(Z[:, 2] ** 2) / 2 == pytest.approx(((rep - rep.mean(axis=0)) ** 2).sum(), rel=1e-10)
    cuts = cut_tree(Zs, n_clusters=range(1, len(X) + 1))
    for k in range(1, len(X) + 1):
        assert same_partition(np.repeat(cut_linkage(Z, k), w), cuts[:, k - 1]), k
    # the weights matter on these data: unit weights give another tree
    assert not np.allclose(weighted_ward_linkage(X)[:, 2], Zs[~zero, 2], rtol=1e-3)


def test_fractional_weights_are_the_limit_of_repetition() -> None:
    rng = np.random.default_rng(4)
    X, w = rng.normal(size=(12, 3)), rng.integers(1, 5, size=12)
    np.testing.assert_allclose(weighted_ward_linkage(X, w / 2.0)[:, 2] * np.sqrt(2), weighted_ward_linkage(X, w)[:, 2])


def test_leaf_means_are_member_means_and_counts() -> None:
    rng = np.random.default_rng(0)
    A, leaf = rng.normal(size=(500, 4)), rng.integers(0, 7, size=500)
    c, n = leaf_means(A, leaf, 9)
    assert n.tolist() == np.bincount(leaf, minlength=9).tolist() and n[7:].tolist() == [0, 0]
    np.testing.assert_allclose(c[:7], np.stack([A[leaf == j].mean(axis=0) for j in range(7)]))
    np.testing.assert_array_equal(c[7:], 0.0)


# --- the leaves path -----------------------------------------------------------------------------
def test_leaf_bookkeeping_adds_up() -> None:
    A, _ = overlapping(n=300)
    c = MiniBatchWardClusterer(n_clusters=4, n_leaves=60, batch_size=256, random_state=0).fit(A)
    assert not c.exact_ and 2 <= c.n_leaves_ <= 60 and (c.leaf_counts_ > 0).all()
    assert c.leaf_counts_.sum() == len(A) and c.linkage_.shape == (c.n_leaves_ - 1, 4)
    assert c.linkage_[-1, 3] == len(A) and np.all(np.diff(c.linkage_[:, 2]) >= 0)
    # each cluster is the union of its leaves: sizes and member means agree with the leaves'
    assert np.bincount(c.leaf_labels_, weights=c.leaf_counts_).tolist() == np.bincount(c.labels_).tolist()
    for k in range(4):
        on = c.leaf_labels_ == k
        np.testing.assert_allclose(c.centroids_[k], np.average(c.leaf_centers_[on], axis=0, weights=c.leaf_counts_[on]))
    # the K-cluster tree cut agrees with cutting the leaf linkage directly
    assert same_partition(c.leaf_labels_, cut_linkage(c.linkage_, 4))
    # predict is the nearest centroid (computed here by brute force)
    d = ((A[:, None, :] - c.centroids_[None]) ** 2).sum(axis=2)
    np.testing.assert_array_equal(c.predict(A), d.argmin(axis=1))


def test_repeated_profiles_fewer_than_the_leaves_are_ward_on_the_distinct_ones() -> None:
    rng = np.random.default_rng(5)
    distinct = rng.normal(size=(30, 6))
    A = np.repeat(distinct, 10, axis=0)                                # N = 300 > n_leaves = 100 > 30 distinct
    c = MiniBatchWardClusterer(n_clusters=4, n_leaves=100, batch_size=64, random_state=0).fit(A)
    assert not c.exact_ and c.n_leaves_ == 30
    np.testing.assert_array_equal(c.labels_, AgglomerativeClusterer(n_clusters=4).fit(A).labels_)


def test_same_random_state_same_result() -> None:
    A, _ = overlapping(n=200)
    a = MiniBatchWardClusterer(n_clusters=4, n_leaves=40, batch_size=128, random_state=3).fit(A)
    b = clone(a).fit(A)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    np.testing.assert_array_equal(a.leaf_centers_, b.leaf_centers_)
    np.testing.assert_array_equal(a.linkage_, b.linkage_)


def noisy_families(n: int = 400, extra_sd: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """tests.helpers' three families with ``extra_sd`` m/s² more noise per point (N = 3 n)."""
    A, fam = families(n=n)
    return A + extra_sd * np.random.default_rng(11).standard_normal(A.shape), fam


def ess(A: np.ndarray, labels: np.ndarray) -> float:
    """Within-cluster sum of squares, Ward's objective."""
    return float(sum(((A[labels == k] - A[labels == k].mean(axis=0)) ** 2).sum() for k in np.unique(labels)))


@pytest.mark.parametrize(("k", "bound"), [(3, 0.99), (4, 0.85), (5, 0.7)])
def test_agrees_with_ward_on_twin_like_families(k: int, bound: float) -> None:
    # N = 1200 > 100 leaves. K = 3 is the families' split; at K = 4, 5 Ward splits a family where its own
    # cut is fragile (plain Ward on these profiles + 0.01 m/s² jitter has ARI 0.92 / 0.78 with itself)
    A, fam = noisy_families()
    ward = AgglomerativeClusterer(n_clusters=k).fit(A).labels_
    aris = [adjusted_rand_score(ward, MiniBatchWardClusterer(n_clusters=k, n_leaves=100, batch_size=512,
                                                             random_state=s).fit(A).labels_) for s in range(3)]
    assert min(aris) >= bound, aris


@pytest.mark.parametrize("k", [3, 5])
def test_its_within_cluster_sum_of_squares_is_wards_where_wards_own_cut_is_fragile(k: int) -> None:
    # on strongly overlapping families Ward's top merges are near-ties (0.01 m/s² of jitter moves Ward's
    # own K = 3 cut to ARI 0.44 with itself), so agreement in ARI is no yardstick there; the objective is
    A, _ = overlapping(n=400)
    w = ess(A, AgglomerativeClusterer(n_clusters=k).fit(A).labels_)
    ratios = [ess(A, MiniBatchWardClusterer(n_clusters=k, n_leaves=100, batch_size=512, random_state=s).fit(A).labels_) / w
              for s in range(3)]
    assert max(ratios) <= 1.03, ratios


# --- arguments and the registry ------------------------------------------------------------------
@pytest.mark.parametrize(("arg", "value"), [("n_leaves", 1), ("n_leaves", 2.5), ("n_leaves", True),
                                            ("batch_size", 0), ("max_iter", 0), ("max_iter", None)])
def test_bad_arguments_are_value_errors_naming_them(arg: str, value: object) -> None:
    A, _ = families()
    with pytest.raises(ValueError, match=rf"MiniBatchWardClusterer: {arg} = .* is invalid"):
        MiniBatchWardClusterer(**{arg: value}).fit(A)


def test_more_clusters_than_leaves_is_a_value_error() -> None:
    A, _ = families()                                                   # 60 profiles > 5 leaves
    with pytest.raises(ValueError, match=r"n_clusters = 6 is invalid with n_leaves = 5"):
        MiniBatchWardClusterer(n_clusters=6, n_leaves=5).fit(A)
    with pytest.raises(ValueError, match="positive weights"):
        weighted_ward_linkage(np.zeros((3, 2)), np.array([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="n_clusters = 4 is invalid for 3 points"):
        cut_linkage(weighted_ward_linkage(np.eye(3)), 4)


def test_registered_as_a_fast_profile_clusterer() -> None:
    c = get("clusterer", "minibatch_ward")
    assert c.cls is MiniBatchWardClusterer and not c.tags["paper"]
    assert (c.tags["input"], c.tags["cost"], c.tags["requires"]) == ("profiles", "fast", "")
    assert isinstance(c.build(), MiniBatchWardClusterer)
