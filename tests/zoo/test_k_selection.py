"""K selectors: the estimator interface (fit / select), known answers, BIC selection, bad input, configs."""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np
import pytest
import yaml
from sklearn.base import clone
from sklearn.metrics import silhouette_score

from copacc.zoo.clustering import AgglomerativeClusterer, GaussianMixtureClusterer, KMeansClusterer
from copacc.zoo.k_selection import BestSilhouette, BicSelection, FixedK, SilhouetteStability, k_range, silhouette_curve
from copacc.zoo.ts_clustering import TslearnKMeansClusterer
from tests.helpers import L, families

CONF = Path(__file__).resolve().parents[2] / "conf" / "model" / "k_selection"


def blobs(k: int = 3, n: int = 40, d: int = 6, seed: int = 0) -> np.ndarray:
    """``k`` separated isotropic Gaussian blobs (centres 3 apart, sd 0.3) of ``n`` points in ``d`` dims."""
    rng = np.random.default_rng(seed)
    return np.repeat(3.0 * np.eye(k, d), n, axis=0) + 0.3 * rng.standard_normal((k * n, d))


SELECTORS = {
    "silhouette_stability": SilhouetteStability(k_max=5),
    "best_silhouette": BestSilhouette(k_max=5, clusterer=KMeansClusterer(n_init=2, random_state=0)),
    "bic": BicSelection(k_max=5, clusterer=GaussianMixtureClusterer(n_init=1, random_state=0)),
    "fixed": FixedK(3),
}


@pytest.mark.parametrize("name", SELECTORS)
def test_fit_sets_k_scores_and_n_features_and_select_agrees(name: str) -> None:
    A, _ = families()
    sel = clone(SELECTORS[name])
    assert sel.fit(A) is sel
    assert sel.n_features_in_ == L and isinstance(sel.k_, int)
    assert sorted(sel.scores_) == ([] if name == "fixed" else [2, 3, 4, 5])
    assert clone(SELECTORS[name]).select(A) == sel.k_


@pytest.mark.parametrize("name", ["best_silhouette", "bic"])
def test_three_families_give_three(name: str) -> None:
    assert clone(SELECTORS[name]).select(families()[0]) == 3


def test_bic_selection_picks_three_on_three_blobs_and_scores_are_bics() -> None:
    A = blobs()
    sel = BicSelection(k_max=6, clusterer=GaussianMixtureClusterer(n_init=1, random_state=0)).fit(A)
    assert sel.k_ == 3 == min(sel.scores_, key=sel.scores_.get)
    assert sel.scores_[3] < sel.scores_[2] - 100                    # one blob fewer is far worse
    bic4 = GaussianMixtureClusterer(n_clusters=4, n_init=1, random_state=0).fit(A).bic_
    assert sel.scores_[4] == pytest.approx(bic4)
    # the default clusterer (full-covariance mixture on 5 PCs) finds 3 and 2 blobs too
    assert BicSelection(k_max=4, random_state=0).select(A) == 3
    assert BicSelection(k_max=4, random_state=0).select(blobs(k=2, n=60)) == 2


def test_bic_selection_random_state_reaches_the_clusterer_and_makes_it_reproducible() -> None:
    A, _ = families()
    a = BicSelection(k_max=5, random_state=3).fit(A).scores_
    assert BicSelection(k_max=5, random_state=3).fit(A).scores_ == a
    given = GaussianMixtureClusterer(n_init=1, random_state=1)
    b = BicSelection(k_max=5, clusterer=given, random_state=3).fit(A).scores_
    assert b == BicSelection(k_max=5, clusterer=clone(given).set_params(random_state=3)).fit(A).scores_
    assert given.random_state == 1                                   # the given instance is untouched


def test_bic_selection_needs_a_clusterer_with_bic() -> None:
    with pytest.raises(ValueError, match=r"AgglomerativeClusterer sets no bic_"):
        BicSelection(clusterer=AgglomerativeClusterer()).fit(blobs())


def test_best_silhouette_finds_the_peak_and_stability_the_plateau() -> None:
    A = blobs(k=4)
    assert BestSilhouette(k_max=7).select(A) == 4
    curve = SilhouetteStability(k_max=7).fit(A).scores_
    assert max(curve, key=curve.get) == 4
    # on a rising curve the paper's rule stops at k_min (module docstring)
    assert SilhouetteStability(k_max=7).select(A) == 2


@pytest.mark.slow   # numba kernels of tslearn
def test_silhouette_of_a_dtw_clusterer_is_the_euclidean_silhouette_of_its_labels() -> None:
    A, _ = families(n=10)
    dtw = TslearnKMeansClusterer(max_iter=3, random_state=0)
    curve = silhouette_curve(A, 2, 3, dtw)
    for k, s in curve.items():
        lab = clone(dtw).set_params(n_clusters=k).fit(A).labels_
        assert s == pytest.approx(silhouette_score(A, lab, metric="euclidean"))


@pytest.mark.parametrize("kw, match", [({"k_min": 1}, "k_min"), ({"k_min": 4, "k_max": 4}, "k_min"),
                                       ({"k_min": 2.0}, "integers")])
def test_bad_k_range_is_a_value_error(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        BicSelection(**kw).fit(blobs())
    with pytest.raises(ValueError, match=match):
        BestSilhouette(**kw).fit(blobs())


def test_too_few_profiles_and_bad_fixed_k() -> None:
    assert list(k_range(6, 2, 8)) == [2, 3, 4, 5]
    with pytest.raises(ValueError, match="too few"):
        SilhouetteStability().fit(np.zeros((2, 4)))
    with pytest.raises(ValueError, match=r"k_selection.k = 11 is invalid.*n_samples = 10"):
        FixedK(11).fit(np.zeros((10, 4)))
    with pytest.raises(ValueError, match="NaN"):
        BestSilhouette().fit(np.full((10, 4), np.nan))


@pytest.mark.parametrize("path", sorted(CONF.glob("*.yaml")), ids=lambda p: p.stem)
def test_k_selection_config_holds_exactly_the_constructor_arguments(path: Path) -> None:
    cfg = yaml.safe_load(path.read_text())
    module, _, name = cfg.pop("_target_").rpartition(".")
    cls = getattr(__import__(module, fromlist=[name]), name)
    assert set(cfg) == set(inspect.signature(cls.__init__).parameters) - {"self"}
    assert path.read_text().startswith("# ")
    assert cls(**cfg).get_params() == {**cls().get_params(), **cfg}


# ----------------------------------------------------------------------------------- gap statistic

def test_gap_statistic_finds_the_blobs_and_its_scores_are_gaps() -> None:
    from copacc.zoo.k_selection import GapStatistic, within_dispersion
    A = blobs(k=4, n=25)
    sel = GapStatistic(k_max=7, n_references=10, random_state=0).fit(A)
    assert sel.k_ == 4 and sorted(sel.scores_) == [2, 3, 4, 5, 6, 7]
    assert sel.scores_[4] > sel.scores_[3] + 0.5                    # two blobs merged is far worse
    assert sel.gap_se_[4] > 0
    # a ratio of dispersions: the same gaps in other units and at another origin (references follow the data)
    moved = GapStatistic(k_max=7, n_references=10, random_state=0).fit(1000.0 * A - 7.0)
    assert moved.scores_ == pytest.approx(sel.scores_, rel=1e-9)
    assert within_dispersion(A, np.zeros(len(A), int)) == pytest.approx(((A - A.mean(0)) ** 2).sum())
    assert GapStatistic(k_max=7, n_references=10, random_state=0).select(A) == 4   # seeded: reproducible
    # on one Gaussian cloud there is no structure: the smallest K of the range
    rng = np.random.default_rng(1)
    assert GapStatistic(k_max=6, n_references=10, random_state=0).select(rng.standard_normal((100, 5))) == 2


def test_gap_statistic_skips_a_k_that_leaves_a_tiny_cluster() -> None:
    from copacc.zoo.k_selection import GapStatistic
    A = np.vstack([blobs(k=3, n=20), 3.0 * np.ones((2, 6)) * [[-1], [-1.05]]])   # 3 blobs + a 2-point outlier pair
    free = GapStatistic(k_max=6, n_references=10, min_cluster_size=1, random_state=0).fit(A)
    assert free.k_ == 4 and free.min_sizes_[4] == 2                 # the pair is a cluster of its own
    strict = GapStatistic(k_max=6, n_references=10, min_cluster_size=5, random_state=0).fit(A)
    assert strict.k_ == 3 and strict.min_sizes_[3] >= 5
    with pytest.raises(ValueError, match=r"every K in \[2, 3\] leaves a cluster smaller than min_cluster_size = 50"):
        GapStatistic(k_max=3, n_references=3, min_cluster_size=50).fit(A)
    with pytest.raises(ValueError, match=r"k_selection.n_references = 1 is invalid"):
        GapStatistic(n_references=1).fit(A)


# ----------------------------------------------------------------------------------- sampled silhouette

def test_a_sampled_silhouette_is_the_exact_one_on_its_sample_and_selects_the_exact_k() -> None:
    from copacc.zoo.k_selection import silhouette_sample
    A, _ = families(n=400, seed=3)                                   # (1200, L)
    exact = silhouette_curve(A, 2, 6)
    sampled = silhouette_curve(A, 2, 6, sample_size=500, random_state=7)
    # known answer: every K clustered on all events, scored on the same 500 of them
    idx = silhouette_sample(len(A), 500, 7)
    for k, v in sampled.items():
        lab = AgglomerativeClusterer(n_clusters=k).fit(A).labels_
        assert v == pytest.approx(silhouette_score(A[idx], lab[idx]), abs=1e-12)
    assert sampled != exact                                          # not all events were scored
    assert max(abs(sampled[k] - exact[k]) for k in exact) < 0.02
    for cls in (SilhouetteStability, BestSilhouette):
        assert cls(k_max=6, sample_size=500, random_state=7).select(A) == cls(k_max=6).select(A)
    # a sample as large as the data is the exact curve; the same seed draws the same sample
    assert silhouette_curve(A, 2, 4, sample_size=len(A), random_state=1) == silhouette_curve(A, 2, 4)
    assert silhouette_curve(A, 2, 4, sample_size=50, random_state=1) == silhouette_curve(A, 2, 4, sample_size=50,
                                                                                        random_state=1)


@pytest.mark.parametrize("kw, match", [({"sample_size": 1}, "sample_size = 1"), ({"sample_size": 2.5}, "sample_size"),
                                       ({"sample_size": 10, "random_state": -1}, "random_state"),
                                       ({"random_state": -1}, "random_state"),
                                       ({"sample_size": 8}, r"sample_size = 8 .* expected an integer > 8")])
def test_a_bad_sample_size_or_seed_is_a_value_error(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        SilhouetteStability(**kw).fit(blobs())
