"""K selection, clustering and the hybrid predictor: known answers, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.ensemble import RandomForestClassifier

from copacc.zoo.clustering import AgglomerativeClusterer
from copacc.zoo.decoders import CentroidDecoder
from copacc.zoo.k_selection import BestSilhouette, FixedK, SilhouetteStability, stability_rule
from copacc.zoo.pipeline import HybridProfilePredictor

TAU = np.linspace(0, 1, 100)


def synthetic(seed: int = 0, n: tuple[int, int, int] = (60, 35, 35)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Three profile families (passive, moderate, aggressive bumps) whose class follows x[:, 0]."""
    rng = np.random.default_rng(seed)
    X, A, y = [], [], []
    for k, ((lo, hi), tp, m) in enumerate([((1.5, 2.1), 0.15, n[2]), ((0.7, 1.1), 0.25, n[1]),
                                           ((0.05, 0.25), 0.3, n[0])]):
        amp = rng.uniform(lo, hi, m)
        x0 = k + 0.2 * rng.standard_normal(m)
        X.append(np.column_stack([x0, amp + 0.05 * rng.standard_normal(m), rng.standard_normal(m)]))
        A.append(amp[:, None] * (TAU / tp) * np.exp(1 - TAU / tp) + 0.05 * rng.standard_normal((m, 100)))
        y.append(np.full(m, k))
    return np.vstack(X), np.vstack(A), np.concatenate(y)


def test_stability_rule_known_answers() -> None:
    assert stability_rule({2: 0.52, 3: 0.44, 4: 0.46, 5: 0.46}, 0.05) == 3     # the twin's curve shape
    assert stability_rule({2: 0.52, 3: 0.44, 4: 0.46}, 0.09) == 2              # a large threshold stops at 2
    assert stability_rule({2: 0.9, 3: 0.7, 4: 0.5}, 0.05) == 4                 # never stable: k_max
    assert stability_rule({2: 0.7, 3: 0.8, 4: 0.5}, 0.05) == 2                 # a rising curve stops at once
    assert stability_rule({2: 0.7, 3: 0.8, 4: 0.5}, 0.05, absolute=True) == 4


def test_k_selection_on_profiles_with_known_structure() -> None:
    _, A, y = synthetic()
    best = BestSilhouette(k_min=2, k_max=8)
    assert best.select(A) == 3                                                   # silhouette peaks at the truth
    stab = SilhouetteStability(k_min=2, k_max=8, threshold=0.05)
    k = stab.select(A)
    # the literal rule is a plateau detector: with the silhouette *rising* from K=2 to the true K=3
    # its first "drop" is negative, so it stops at 2 (documented behaviour, see copacc.zoo.k_selection)
    assert stab.scores_[3] > stab.scores_[2] and k == 2


def test_ward_recovers_the_families_and_orders_them() -> None:
    from sklearn.metrics import adjusted_rand_score
    _, A, y = synthetic()
    c = AgglomerativeClusterer(n_clusters=3).fit(A)
    assert adjusted_rand_score(y, c.labels_) > 0.95
    assert np.all(np.diff(c.centroids_.mean(axis=1)) < 0)                        # cluster 0 = most aggressive
    np.testing.assert_allclose(c.centroids_[0], A[c.labels_ == 0].mean(axis=0))
    assert (c.predict(A) == c.labels_).mean() > 0.95


def _hybrid(k: object = None, decoder: object = None) -> HybridProfilePredictor:
    return HybridProfilePredictor(AgglomerativeClusterer(), k or FixedK(3),
                                  RandomForestClassifier(n_estimators=50, random_state=0), decoder or CentroidDecoder())


def test_hybrid_predicts_centroid_plus_residual() -> None:
    X, A, y = synthetic()
    p = _hybrid().fit(X, A)
    lab = p.predict_labels(X)
    np.testing.assert_allclose(p.predict(X), p.centroids_[lab])                  # the decoder adds zero
    assert p.predict_cluster_proba(X).shape == (len(X), 3)
    assert (p.predict_labels(X) == p.labels_).mean() > 0.95
    clone(p)                                                                      # get_params-clean


def test_hybrid_bad_input() -> None:
    X, A, y = synthetic()
    Xn = X.copy()
    Xn[5, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN/inf in rows \[5\]"):
        _hybrid().fit(Xn, A)
    with pytest.raises(ValueError, match="profiles must be"):
        _hybrid().fit(X, A[:-1])
    # a cluster with one member: a clear error naming it
    A1 = A.copy()
    A1[0] = 50.0
    with pytest.raises(ValueError, match=r"cluster\(s\) \[0\] have fewer than 2 members"):
        _hybrid(FixedK(4)).fit(X, A1)
    with pytest.raises(ValueError, match="k_selection.k"):
        FixedK(500).select(A)


def test_predicted_train_labels_keep_clusters_the_classifier_never_predicts() -> None:
    """With a classifier that only ever predicts the majority cluster, the decoder must still know
    every cluster (oracle labels, or a test event put there): those events keep their true label."""
    from sklearn.dummy import DummyClassifier

    from copacc.zoo.clustering import AgglomerativeClusterer
    from copacc.zoo.decoders import RidgeDecoder
    from copacc.zoo.k_selection import FixedK
    from copacc.zoo.pipeline import HybridProfilePredictor
    rng = np.random.default_rng(0)
    X = rng.normal(size=(40, 3))
    level = np.repeat([0.0, 1.0, 2.0], [30, 6, 4])
    A = level[:, None] + 0.01 * rng.normal(size=(40, 10))
    p = HybridProfilePredictor(AgglomerativeClusterer(), FixedK(3), DummyClassifier(), RidgeDecoder(),
                               train_labels="predicted").fit(X, A)
    assert set(p.decoder_.classes_.tolist()) == {0, 1, 2}
    out = p.predict_with_labels(X, p.labels_)                 # every cluster decodes
    assert np.abs(out - A).max() < 0.2


def test_k_selection_varies_the_pipeline_s_clusterer() -> None:
    from copacc.zoo.clustering import AgglomerativeClusterer, GaussianMixtureClusterer, KMeansClusterer
    from copacc.zoo.k_selection import BicSelection, SilhouetteStability
    from copacc.zoo.pipeline import selector_for
    assert isinstance(selector_for(SilhouetteStability(), KMeansClusterer()).clusterer, KMeansClusterer)
    own = AgglomerativeClusterer(linkage="average")
    assert selector_for(SilhouetteStability(clusterer=own), KMeansClusterer()).clusterer.linkage == "average"
    assert selector_for(BicSelection(), AgglomerativeClusterer()).clusterer is None          # Ward has no BIC: own default
    assert isinstance(selector_for(BicSelection(), GaussianMixtureClusterer()).clusterer, GaussianMixtureClusterer)


# ------------------------------------------------------------------------------ soft prediction

def test_soft_prediction_is_the_probability_weighted_mixture_of_the_clusters() -> None:
    from copacc.zoo.decoders import RidgeDecoder
    X, A, y = synthetic()
    hard = _hybrid(decoder=RidgeDecoder()).fit(X, A)
    soft = clone(hard).set_params(prediction="soft").fit(X, A)
    P = soft.predict_cluster_proba(X)                                             # (N, K)
    expected = sum(P[:, [k]] * soft.predict_with_labels(X, np.full(len(X), k)) for k in range(soft.k_))
    np.testing.assert_allclose(soft.predict(X), expected, atol=1e-12)
    # where the classifier is certain the two agree; where it hesitates, soft lies between the clusters
    sure = P.max(axis=1) == 1.0
    assert sure.sum() > 10 and (~sure).sum() > 0
    np.testing.assert_allclose(soft.predict(X[sure]), hard.predict(X[sure]), atol=1e-12)
    assert not np.allclose(soft.predict(X[~sure]), hard.predict(X[~sure]))
    with pytest.raises(ValueError, match=r"prediction = 'mean' is invalid: expected 'hard' or 'soft'"):
        clone(hard).set_params(prediction="mean").fit(X, A)
