"""Clusterers: known answers on synthetic profile families, the ordering and centroid contract,
time-shift invariance of the DTW / k-Shape clusterers, bad input, the Hydra configs.

k-Shape tests are ``slow``: tslearn compiles k-Shape's numba kernels in ~15-20 s per process.
"""

from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import yaml
from sklearn.base import clone
from sklearn.metrics import adjusted_rand_score

from copacc.zoo.clustering import AgglomerativeClusterer, GaussianMixtureClusterer, KMeansClusterer, ProfileClusterer
from copacc.zoo.ts_clustering import KShapeClusterer, SktimeClusterer, TslearnKMeansClusterer, z_normalise
from tests.helpers import TAU, L, families

CONF = Path(__file__).resolve().parents[2] / "conf" / "model"


def shifted(n: int = 20, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Family 0: a narrow 1.5 m/s² pulse at a random time in [0.2, 0.8]; family 1: a rise to 0.5 m/s²."""
    rng = np.random.default_rng(seed)
    c = rng.uniform(0.2, 0.8, (n, 1))
    pulses = 1.5 * np.exp(-0.5 * ((TAU - c) / 0.05) ** 2)
    rises = np.tile(0.5 * (1 - np.exp(-TAU / 0.1)), (n, 1))
    return np.vstack([pulses, rises]) + 0.03 * rng.standard_normal((2 * n, L)), np.repeat([0, 1], n)


slow = pytest.mark.slow
CLUSTERERS: dict[str, tuple[Callable[..., ProfileClusterer], tuple]] = {
    "ward": (lambda **kw: AgglomerativeClusterer(**kw), ()),
    "average": (lambda **kw: AgglomerativeClusterer(linkage="average", **kw), ()),
    "complete": (lambda **kw: AgglomerativeClusterer(linkage="complete", **kw), ()),
    "kmeans": (lambda **kw: KMeansClusterer(n_init=3, random_state=0, **kw), ()),
    "gmm": (lambda **kw: GaussianMixtureClusterer(n_init=1, random_state=0, **kw), ()),
    # the tslearn / sktime members compile numba kernels on first use (5-20 s per process): slow
    "dtw_kmeans": (lambda **kw: TslearnKMeansClusterer(max_iter=5, random_state=0, **kw), (slow,)),
    "soft_dtw_kmeans": (lambda **kw: TslearnKMeansClusterer(metric="softdtw", max_iter=5, random_state=0, **kw), (slow,)),
    "kshape": (lambda **kw: KShapeClusterer(max_iter=20, random_state=0, **kw), (slow,)),
    "sktime_kmedoids": (lambda **kw: SktimeClusterer(random_state=0, **kw), (slow,)),
}
PARAMS = [pytest.param(name, id=name, marks=marks) for name, (_, marks) in CLUSTERERS.items()]
STOCHASTIC = [p for p in PARAMS if p.id not in ("ward", "average", "complete")]
# methods whose labels_ are, by construction, their own predict on the training profiles
# (Ward's labels come from the merge tree, its predict is the nearest centroid: nearly equal)
PREDICT_IS_LABELS = {"kmeans", "gmm", "dtw_kmeans", "soft_dtw_kmeans", "kshape", "sktime_kmedoids"}


def make(name: str, **kw) -> ProfileClusterer:
    return CLUSTERERS[name][0](**kw)


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray]:
    return families()


@pytest.mark.parametrize("name", PARAMS)
def test_recovers_three_families_with_ordered_labels_and_member_mean_centroids(name: str, data) -> None:
    A, fam = data
    c = make(name, n_clusters=3).fit(A)
    assert adjusted_rand_score(fam, c.labels_) >= 0.9
    # ordered: each family's majority label is its rank by mean profile value (family k -> label k)
    assert [int(np.bincount(c.labels_[fam == k]).argmax()) for k in range(3)] == [0, 1, 2]
    assert c.n_clusters_ == 3 and c.n_features_in_ == L and c.labels_.dtype.kind == "i"
    means = np.stack([A[c.labels_ == k].mean(axis=0) for k in range(3)])
    np.testing.assert_allclose(c.centroids_, means)
    assert np.all(np.diff(c.centroids_.mean(axis=1)) < 0)
    pred = c.predict(A)
    if name in PREDICT_IS_LABELS:
        np.testing.assert_array_equal(pred, c.labels_)
    else:
        assert np.mean(pred == c.labels_) >= 0.95
    # new profiles of the same families go to their family's cluster
    A_new, fam_new = families(seed=7)
    assert np.mean(c.predict(A_new) == fam_new) >= 0.95


@pytest.mark.parametrize("name", STOCHASTIC)
def test_same_random_state_gives_identical_labels(name: str, data) -> None:
    A, _ = data
    a = make(name, n_clusters=4).fit(A)
    b = clone(a).fit(A)
    np.testing.assert_array_equal(a.labels_, b.labels_)
    np.testing.assert_array_equal(a.centroids_, b.centroids_)


@pytest.mark.parametrize("name", PARAMS)
@pytest.mark.parametrize("k", [0, 61, 2.5, True])
def test_bad_n_clusters_is_a_value_error_naming_it(name: str, k: object, data) -> None:
    A, _ = data
    with pytest.raises(ValueError, match=r"n_clusters = .* is invalid.*n_samples = 60"):
        make(name, n_clusters=k).fit(A)


@slow   # numba kernels of tslearn / sktime
@pytest.mark.parametrize("name", ["dtw_kmeans", "soft_dtw_kmeans", "sktime_kmedoids", "kshape"])
def test_time_shifted_family_stays_together_under_warping_but_euclidean_splits_it(name: str) -> None:
    A, fam = shifted()
    assert adjusted_rand_score(fam, KMeansClusterer(n_clusters=2, random_state=0).fit(A).labels_) < 0.3
    assert adjusted_rand_score(fam, AgglomerativeClusterer(n_clusters=2).fit(A).labels_) < 0.3
    # the pulses are up to 0.6 L = 30 samples apart: the DTW band must not forbid that alignment
    kw = {"sakoe_chiba_radius": None} if name.endswith("dtw_kmeans") else {}
    c = make(name, n_clusters=2, **kw).fit(A)
    assert adjusted_rand_score(fam, c.labels_) >= 0.9
    A_new, fam_new = shifted(seed=3)
    assert adjusted_rand_score(fam_new, c.predict(A_new)) >= 0.9


@slow   # numba kernels of tslearn
@pytest.mark.parametrize("metric", ["dtw", "softdtw"])
def test_a_narrow_sakoe_chiba_band_makes_dtw_split_the_shifted_family_like_euclidean(metric: str) -> None:
    A, fam = shifted()
    c = TslearnKMeansClusterer(n_clusters=2, metric=metric, max_iter=5, sakoe_chiba_radius=2, random_state=0)
    # far from the ARI 1.0 of the unconstrained band (seeds 0..5 gave 0.03-0.35 on tslearn 0.10 and 0.11,
    # whose initialisations differ)
    assert adjusted_rand_score(fam, c.fit(A).labels_) < 0.5
    assert adjusted_rand_score(fam, clone(c).set_params(sakoe_chiba_radius=None).fit(A).labels_) >= 0.9


@slow
def test_kshape_ignores_amplitude_and_predicts_more_profiles_than_it_was_fitted_on() -> None:
    rng = np.random.default_rng(0)
    bump = np.exp(-0.5 * ((TAU - 0.4) / 0.1) ** 2)
    A = np.vstack([2.0 * bump, 0.5 * bump]).repeat(10, axis=0) + 0.02 * rng.standard_normal((20, L))
    same = np.repeat([0, 1], 10)
    assert adjusted_rand_score(same, KShapeClusterer(n_clusters=2, random_state=0).fit(A).labels_) < 0.3
    # two shapes; predict on 30 x more profiles than fitted (tslearn's own predict reads past its norms)
    S, fam = shifted(n=5)
    c = KShapeClusterer(n_clusters=2, random_state=0).fit(S)
    S_new, fam_new = shifted(n=150, seed=1)
    assert adjusted_rand_score(fam_new, c.predict(S_new)) >= 0.9
    flat = np.full((1, L), 0.5)            # a constant profile: no shape -> nearest Euclidean centroid
    assert c.predict(flat).tolist() == [int(((c.centroids_ - flat) ** 2).sum(axis=1).argmin())]


def test_z_normalise_marks_constant_profiles_and_refuses_single_samples() -> None:
    Z, flat = z_normalise(np.array([[1.0, 3.0], [2.0, 2.0]]))
    assert Z.tolist() == [[-1.0, 1.0], [0.0, 0.0]] and flat.tolist() == [False, True]
    with pytest.raises(ValueError, match="n_features = 1"):
        z_normalise(np.ones((3, 1)))


def test_gaussian_mixture_bic_and_posterior(data) -> None:
    A, fam = data
    g = GaussianMixtureClusterer(n_clusters=3, n_pca=3, random_state=0).fit(A)
    assert g.bic_ == pytest.approx(g.bic(A))
    assert g.bic(A + 5.0) > g.bic_ + 1e3                     # far-away profiles are unlikely
    P = g.predict_proba(A)
    np.testing.assert_allclose(P.sum(axis=1), 1.0)
    np.testing.assert_array_equal(P.argmax(axis=1), g.labels_)
    assert g.means_.shape == (3, 3) and g.cluster_centers_.shape == (3, L)
    # more components than the data support has a higher (worse) BIC than the true 3
    assert GaussianMixtureClusterer(n_clusters=6, n_pca=3, random_state=0).fit(A).bic_ > g.bic_
    with pytest.raises(ValueError, match="n_pca"):
        GaussianMixtureClusterer(n_pca=0).fit(A)


class _Gappy(ProfileClusterer):
    """Returns raw labels 0 and 2 only (raw cluster 1 empty), as a mixture with an unused component."""

    def __init__(self, n_clusters: int = 3) -> None:
        self.n_clusters = n_clusters

    def _fit(self, A: np.ndarray) -> np.ndarray:
        return np.where(A[:, 0] > 0.5, 2, 0)

    def _predict_raw(self, A: np.ndarray) -> np.ndarray:
        return np.ones(len(A), int)                          # always the empty raw cluster


def test_empty_clusters_are_relabelled_with_a_warning() -> None:
    A = np.array([[0.0, 0.0], [0.1, 0.0], [1.0, 1.0], [0.9, 1.0]])
    with pytest.warns(UserWarning, match=r"_Gappy\(n_clusters=3\) found only 2 non-empty clusters"):
        c = _Gappy().fit(A)
    assert c.n_clusters_ == 2 and c.labels_.tolist() == [1, 1, 0, 0]
    # a profile the method puts in its empty cluster goes to the nearest Euclidean centroid
    assert c.predict(np.array([[0.95, 1.0], [0.0, 0.1]])).tolist() == [0, 1]


def test_sktime_adapter_passes_n_clusters_and_refuses_clusterers_without_it(data) -> None:
    from sktime.clustering.dbscan import TimeSeriesDBSCAN
    from sktime.clustering.k_means import TimeSeriesKMeans
    A, fam = data
    base = TimeSeriesKMeans(n_clusters=8, metric="euclidean", init_algorithm="kmeans++", n_init=2, max_iter=20,
                            random_state=1)
    c = SktimeClusterer(clusterer=base, n_clusters=3).fit(A)
    assert c.clusterer_.n_clusters == 3 and base.n_clusters == 8          # the given instance is untouched
    assert c.clusterer_.random_state == 1                                 # random_state=None keeps its own
    assert adjusted_rand_score(fam, c.labels_) >= 0.9
    assert SktimeClusterer(clusterer=base, random_state=5).fit(A).clusterer_.random_state == 5
    with pytest.raises(ValueError, match="TimeSeriesDBSCAN has no n_clusters"):
        SktimeClusterer(clusterer=TimeSeriesDBSCAN(distance="euclidean")).fit(A)   # sktime < 1.x: no default


def test_sktime_kmeans_random_init_empties_a_cluster_and_is_relabelled(data) -> None:
    # sktime's "random" init starts from random *assignments*: all centres near the grand mean
    from sktime.clustering.k_means import TimeSeriesKMeans
    A, _ = data
    base = TimeSeriesKMeans(metric="euclidean", init_algorithm="random", n_init=1, max_iter=20, random_state=1)
    with pytest.warns(UserWarning, match=r"SktimeClusterer\(n_clusters=3\) found only 2 non-empty clusters"):
        c = SktimeClusterer(clusterer=base, n_clusters=3).fit(A)
    assert c.n_clusters_ == 2 and c.centroids_.shape == (2, L) and set(c.labels_) == {0, 1}
    assert set(c.predict(families(seed=3)[0])) <= {0, 1}


def test_dtw_parameters_are_validated(data) -> None:
    A, _ = data
    with pytest.raises(ValueError, match="metric"):
        TslearnKMeansClusterer(metric="euclid").fit(A)
    with pytest.raises(ValueError, match="gamma"):
        TslearnKMeansClusterer(metric="softdtw", gamma=0.0).fit(A)
    with pytest.raises(ValueError, match="sakoe_chiba_radius"):
        TslearnKMeansClusterer(sakoe_chiba_radius=-1).fit(A)


@pytest.mark.parametrize("path", sorted((CONF / "clusterer").glob("*.yaml")), ids=lambda p: p.stem)
def test_clusterer_config_holds_exactly_the_constructor_arguments(path: Path) -> None:
    cfg = yaml.safe_load(path.read_text())
    module, _, name = cfg.pop("_target_").rpartition(".")
    cls = getattr(__import__(module, fromlist=[name]), name)
    assert set(cfg) == set(inspect.signature(cls.__init__).parameters) - {"self"}
    assert path.read_text().startswith("# ")
    if "random_state" in cfg:
        assert cfg["random_state"] == "${seed}"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cls(**{k: v for k, v in cfg.items() if k not in ("random_state", "clusterer")})
