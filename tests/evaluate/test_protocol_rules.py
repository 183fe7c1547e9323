"""The protocol's rules on the small twin, each at the point where a bug would change the verdict: whose
predictions are scored (the model's, or the oracle labels' only when asked), the oracle's own metrics,
the minimum number of events at its bounds, the grouping unit, the default seed, the classification
metrics of a class that is never predicted, the warnings of settings that do nothing, and what a
model without clusters reports.

Written for mutants of ``copacc/evaluate/protocol.py`` that the protocol tests let live (``make mutants``).
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest

from copacc.evaluate.metrics import profile_metrics
from copacc.evaluate.protocol import ProtocolConfig, _classification, run_protocol
from copacc.zoo.end_to_end import MeanProfile
from tests.evaluate.test_protocol import _paper


@pytest.fixture(scope="module")
def hybrid_runs(small_es):
    """The paper protocol with the paper's hybrid (centroid decoder) scoring its own predictions, and
    again scoring the oracle labels' profiles."""
    es, _ = small_es
    model, pcfg = _paper(["model/decoder=none", "model.classifier.n_estimators=40"])
    own = run_protocol(es, model, pcfg, seed=0)
    orc = run_protocol(es, model, ProtocolConfig(test_labels="oracle"), seed=0)
    return own, orc


def test_the_model_s_own_predictions_are_scored_and_the_oracle_apart(hybrid_runs) -> None:
    own, _ = hybrid_runs
    X, A, dur = own.test.contexts, own.test.profiles, own.test.durations_s
    assert own.metrics["hybrid/test/all/accuracy"] < 1.0           # else the two would coincide
    np.testing.assert_array_equal(own.test_profiles["prediction"], own.model.predict(X))
    orc = own.model.predict_with_labels(X, own.predictions["cluster_true"].to_numpy())
    np.testing.assert_array_equal(own.test_profiles["oracle"], orc)
    assert own.metrics["test/all/mse"] == pytest.approx(profile_metrics(A, own.model.predict(X), dur)["mse"].mean())
    assert own.metrics["hybrid/test/all/oracle_mse"] == pytest.approx(profile_metrics(A, orc, dur)["mse"].mean())
    assert own.metrics["test/all/mse"] != pytest.approx(own.metrics["hybrid/test/all/oracle_mse"])


def test_oracle_labels_score_the_oracle_profiles(hybrid_runs) -> None:
    own, orc = hybrid_runs
    np.testing.assert_array_equal(orc.test_profiles["prediction"], orc.test_profiles["oracle"])
    assert orc.metrics["test/all/mse"] == pytest.approx(own.metrics["hybrid/test/all/oracle_mse"])


def test_the_hybrid_reports_its_silhouette_curve_and_confusion_matrices(hybrid_runs) -> None:
    own, _ = hybrid_runs
    k = int(own.metrics["hybrid/train/k"])
    assert len(own.silhouette) >= 2 and f"hybrid/train/silhouette_k{k}" in own.metrics
    assert own.confusion_test.shape == (k, k) and own.confusion_test.sum() == own.test.n
    assert own.confusion_cv.shape == (k, k) and own.confusion_cv.sum() == own.train.n


def _modes(es, counts: dict[str, int]):
    idx = np.concatenate([np.flatnonzero(es.mode == m)[:n] for m, n in counts.items()])
    return es.subset(np.sort(idx))


def test_the_fewest_events_each_protocol_accepts(small_es) -> None:
    """cv: at least 2 x n_folds events; paper: that, and a test part of at least 2 events."""
    es, _ = small_es
    cv = ProtocolConfig(name="cv", n_folds=2, n_repeats=1)
    assert run_protocol(_modes(es, {"manual": 2, "override": 2}), MeanProfile(), cv).test.n == 4
    with pytest.raises(ValueError, match="3 training events are too few for 2 folds$"):
        run_protocol(_modes(es, {"manual": 2, "override": 1}), MeanProfile(), cv)
    paper = ProtocolConfig(n_folds=2, test_size=0.2)              # ceil(0.2 x 6) = 2 test events
    assert run_protocol(_modes(es, {"manual": 3, "override": 3}), MeanProfile(), paper).test.n == 2
    with pytest.raises(ValueError, match="5 training events are too few for 2 folds and a 20% test part"):
        run_protocol(_modes(es, {"manual": 3, "override": 2}), MeanProfile(), paper)


def test_grouping_by_trip_keeps_each_trip_on_one_side(small_es) -> None:
    es, _ = small_es
    res = run_protocol(es, MeanProfile(), ProtocolConfig(name="cv", n_folds=2, n_repeats=1, group_by="trip"))
    data = es.subset(np.isin(es.mode, ["manual", "override"]))
    assert len(set(data.trip)) == 2 and len(res.predictions) == data.n
    for _, fold in res.predictions.groupby("fold"):
        test_trips = set(fold["trip"])
        train_trips = set(data.trip) - test_trips
        assert len(test_trips) == 1 and len(train_trips) == 1


def test_the_default_seed_is_zero(small_es) -> None:
    es, _ = small_es
    cfg = ProtocolConfig(name="cv", n_folds=3, n_repeats=1)
    a, b = run_protocol(es, MeanProfile(), cfg), run_protocol(es, MeanProfile(), cfg, seed=0)
    assert a.metrics == b.metrics and a.predictions.equals(b.predictions)


def test_a_class_never_predicted_has_precision_zero() -> None:
    cls, cm = _classification(np.array([0, 0, 1, 1]), np.array([0, 0, 0, 0]), 2)
    assert cls["accuracy"] == 0.5
    assert cls["precision_macro"] == pytest.approx((0.5 + 0.0) / 2)       # class 1: no prediction -> 0
    assert cls["recall_macro"] == pytest.approx((1.0 + 0.0) / 2)
    assert cls["f1_macro"] == pytest.approx((2 / 3 + 0.0) / 2)
    assert cm.tolist() == [[2, 0], [2, 0]]


def test_settings_that_do_nothing_say_so_and_a_model_without_clusters_has_no_confusion(small_es, caplog) -> None:
    es, _ = small_es
    with caplog.at_level(logging.WARNING, logger="copacc"):
        res = run_protocol(es, MeanProfile(), ProtocolConfig(test_labels="oracle", cluster_scope="all"))
    said = " ".join(r.getMessage() for r in caplog.records)
    assert "test_labels = oracle has no effect on MeanProfile" in said
    assert "cluster_scope = all has no effect on MeanProfile" in said
    assert res.confusion_cv.shape == (0, 0) and res.confusion_test.shape == (0, 0)
    assert res.silhouette == {} and res.train_labels.shape == (0,)


def test_the_paper_hybrid_warns_of_no_fold_without_a_cluster(small_es, caplog) -> None:
    """The nested CV's warning is for a fold whose training part lacks a cluster, not for every fold; the
    oracle labels have an effect on a hybrid (no warning)."""
    es, _ = small_es
    model, pcfg = _paper(["model/decoder=none", "model/k_selection=fixed", "model.k_selection.k=2",
                          "model.classifier.n_estimators=20"])
    with caplog.at_level(logging.WARNING, logger="copacc"):
        run_protocol(es, model, dataclasses.replace(pcfg, test_labels="oracle"), seed=0)   # it has an effect here
    assert not [r for r in caplog.records if "CV fold: only" in r.getMessage()]
    assert not any("has no effect" in r.getMessage() for r in caplog.records)


def test_the_cv_refit_reports_its_own_silhouette_curve(small_es) -> None:
    """cluster_scope = split in the cv protocol: the K selection's curve is the refitted model's."""
    es, _ = small_es
    model, _ = _paper(["model/decoder=none", "model.classifier.n_estimators=20"])
    res = run_protocol(es, model, ProtocolConfig(name="cv", n_folds=2, n_repeats=1), seed=0)
    assert res.silhouette == dict(res.model.k_selection_.scores_) and len(res.silhouette) >= 2
    assert all(f"hybrid/train/silhouette_k{k}" in res.metrics for k in res.silhouette)


def test_the_cv_refit_on_clusters_of_all_events_reports_their_labels(small_es) -> None:
    """cluster_scope = all in the cv protocol: the refitted model's training labels are the clusters of
    all events (one per event), the clustering the splits were stratified by."""
    es, _ = small_es
    model, _ = _paper(["model/decoder=none", "model.classifier.n_estimators=20"])
    res = run_protocol(es, model, ProtocolConfig(name="cv", n_folds=2, n_repeats=1, cluster_scope="all"), seed=0)
    assert res.train_labels.shape == (res.train.n,) and res.train.n == res.test.n
    np.testing.assert_array_equal(res.train_labels, res.model.labels_)
    assert set(res.train_labels) == set(range(int(res.metrics["hybrid/train/k"])))
