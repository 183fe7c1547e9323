"""The protocol's proper scores of predictive distributions: which models get them, a known-answer test
of where and how they are computed (the test events of each split), the leaderboard's ranking by CRPS
and by coverage nearest its level, and empty cells for a model without a distribution."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
import pytest
from scipy.stats import norm

from copacc.data.eventset import EventSet
from copacc.evaluate.protocol import ProtocolConfig, distribution_metric_keys, run_protocol
from copacc.evaluate.scoring import DIST_METRICS, RELIABILITY_LEVELS, coverage_name
from copacc.zoo.base import BaseProfilePredictor
from copacc.zoo.distribution import PredictiveDistributionMixin, ProfileDistribution, gaussian


def _eventset(n: int = 40, L: int = 12, seed: int = 0) -> EventSet:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 11))
    A = np.outer(X[:, 0], np.sin(np.linspace(0, np.pi, L))) + 0.2 * rng.normal(size=(n, L))
    mode = np.where(np.arange(n) % 3 == 0, "override", "manual")
    return EventSet.from_arrays(contexts=X, profiles=A, durations_s=np.full(n, 5.0), mode=mode, trip=["t"] * n,
                                driver=["d"] * n, event=np.arange(n), t0=np.zeros(n), t_end=np.full(n, 5.0))


class _PointOnly(BaseProfilePredictor):
    """A point model without a distribution: the training mean."""

    def _fit(self, X: np.ndarray, A: np.ndarray) -> _PointOnly:
        self.mean_ = A.mean(axis=0)
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        return np.tile(self.mean_, (len(X), 1))


class _TrainMeanUnitGaussian(PredictiveDistributionMixin, _PointOnly):
    """N(training mean, 1) at every point: its scores on an event depend on which events it trained on."""

    def _predict_dist(self, X: np.ndarray) -> ProfileDistribution:
        return gaussian(self._predict(X), 1.0)


CV = ProtocolConfig(name="cv", n_folds=4, n_repeats=2)


def test_the_scores_are_computed_on_each_split_s_test_events_from_its_training_events() -> None:
    """Known answer: with N(mean of the split's *training* profiles, 1), every event's CRPS, coverage and
    width follow from the split alone. Scored on the training events, or against the mean of all
    events, they would differ."""
    es = _eventset()
    res = run_protocol(es, _TrainMeanUnitGaussian(), CV, seed=0)
    P = res.predictions
    A = es.profiles                                   # every event is a training-mode event here
    pos = {e: i for i, e in enumerate(es.event)}
    for _, g in P.groupby(["repeat", "fold"]):
        test = np.array([pos[e] for e in g["event"]])
        mu = A[np.setdiff1d(np.arange(es.n), test)].mean(axis=0)
        z = A[test] - mu
        crps = (z * (2 * norm.cdf(z) - 1) + 2 * norm.pdf(z) - 1 / np.sqrt(np.pi)).mean(axis=1)
        np.testing.assert_allclose(g["crps"], crps, rtol=1e-10)
        np.testing.assert_allclose(g["coverage90"], (np.abs(z) <= norm.ppf(0.95)).mean(axis=1))
        np.testing.assert_allclose(g["width90"], 2 * norm.ppf(0.95))
        for q in RELIABILITY_LEVELS:
            np.testing.assert_allclose(g[coverage_name(q)], (np.abs(z) <= norm.ppf(0.5 + q / 2)).mean(axis=1))
    over = P["mode"] == "override"
    for m in DIST_METRICS:                            # aggregated like the point metrics: mean over rows
        assert res.metrics[f"test/all/{m}"] == pytest.approx(P[m].mean())
        assert res.metrics[f"test/override/{m}"] == pytest.approx(P.loc[over, m].mean())
    assert 0.3 < res.metrics["test/all/coverage90"] < 1.0                # the design reaches both sides
    assert (P["coverage90"] < 1).any() and (P["coverage90"] > 0).any()
    assert {f"test/all/{m}" for m in DIST_METRICS} <= set(res.folds.columns)


def test_a_model_without_a_distribution_has_no_score_keys_or_columns() -> None:
    res = run_protocol(_eventset(), _PointOnly(), CV, seed=0)
    assert not set(distribution_metric_keys()) & set(res.metrics)
    assert not {*DIST_METRICS, "coverage50"} & set(res.predictions.columns)
    assert "predict_dist_s" not in res.timings


def test_gpr_and_the_hybrid_get_every_score_key() -> None:
    from sklearn.ensemble import RandomForestClassifier

    from copacc.zoo.clustering import AgglomerativeClusterer
    from copacc.zoo.decoders import CentroidDecoder
    from copacc.zoo.k_selection import FixedK
    from copacc.zoo.pipeline import HybridProfilePredictor
    from copacc.zoo.probabilistic import GprProfile
    es = _eventset(n=30)
    cfg = ProtocolConfig(name="cv", n_folds=3, n_repeats=1)
    hybrid = HybridProfilePredictor(AgglomerativeClusterer(), FixedK(2), RandomForestClassifier(20, random_state=0),
                                    CentroidDecoder())
    for model in (GprProfile(n_components=1, random_state=0), hybrid):
        res = run_protocol(es, model, cfg, seed=3)
        keys = set(distribution_metric_keys())
        assert keys <= set(res.metrics), type(model).__name__
        assert np.isfinite([res.metrics[k] for k in keys]).all()
        assert res.metrics["test/all/crps"] > 0 and res.metrics["test/all/width90"] > 0


def test_same_seed_same_scores_and_the_energy_draws_follow_the_seed() -> None:
    es = _eventset()
    a, b, c = (run_protocol(es, _TrainMeanUnitGaussian(), CV, seed=s).predictions for s in (0, 0, 1))
    pd.testing.assert_frame_equal(a, b)
    same = c.set_index(["repeat", "event"]).loc[a.set_index(["repeat", "event"]).index]
    assert not np.array_equal(same["energy"], a["energy"].to_numpy())   # another seed, other splits and draws


def test_oracle_labels_score_the_true_cluster_s_component(monkeypatch) -> None:
    from sklearn.ensemble import RandomForestClassifier

    from copacc.zoo.clustering import AgglomerativeClusterer
    from copacc.zoo.decoders import CentroidDecoder
    from copacc.zoo.k_selection import FixedK
    from copacc.zoo.pipeline import HybridProfilePredictor
    seen: list[Any] = []
    orig = HybridProfilePredictor.predict_dist

    def spy(self, X, **kw):
        seen.append(kw.get("labels"))
        return orig(self, X, **kw)

    monkeypatch.setattr(HybridProfilePredictor, "predict_dist", spy)
    es = _eventset(n=30)
    hybrid = HybridProfilePredictor(AgglomerativeClusterer(), FixedK(2), RandomForestClassifier(20, random_state=0),
                                    CentroidDecoder())
    for labels in ("oracle", "classifier"):
        seen.clear()
        res = run_protocol(es, hybrid, ProtocolConfig(name="cv", n_folds=3, n_repeats=1, test_labels=labels), seed=0)
        if labels == "oracle":     # one component per event, at its true test cluster
            np.testing.assert_array_equal(np.concatenate(seen), res.predictions["cluster_true"])
        else:                      # the mixture over the classifier's clusters
            assert seen == [None, None, None]


# --- statistics and the leaderboard ----------------------------------------------------------------

@pytest.mark.parametrize("metric, expected", [
    ("test/all/crps", "lower"), ("test/override/energy", "lower"), ("test/all/width90", "lower"),
    ("test/all/coverage90", "target"), ("coverage50", "target"),
])
def test_direction_of_the_distribution_scores(metric: str, expected: str) -> None:
    from copacc.evaluate.statistics import better, direction, target
    assert direction(metric) == expected
    if expected == "target":
        assert target(metric) == int(metric[-2:]) / 100 and better(metric).startswith("nearest")


def test_coverage_ranks_nearest_its_level_first() -> None:
    from copacc.evaluate.statistics import friedman_nemenyi, ranks
    assert ranks({"wide": 0.99, "good": 0.91, "narrow": 0.70}, "test/all/coverage90") == \
        {"wide": 2.0, "good": 1.0, "narrow": 3.0}
    scores = pd.DataFrame({"wide": [0.99, 0.98], "good": [0.9, 0.88], "narrow": [0.6, 0.7]})
    assert friedman_nemenyi(scores, "coverage90").avg_ranks.index.tolist() == ["good", "wide", "narrow"]


def _runs_and_predictions() -> tuple[pd.DataFrame, dict[str, pd.DataFrame]]:
    runs = pd.DataFrame({"run_id": ["a", "b", "c"], "config_id": ["A", "B", "C"],
                         "label": ["gpr", "hybrid", "point"], "stratum": "s0"})
    base = pd.DataFrame({"repeat": 0, "trip": "t", "event": np.arange(6), "mode": "override",
                         "mse": [1.0, 2, 3, 4, 5, 6]})
    a = base.assign(crps=[0.3] * 6, coverage90=[0.8, 0.8, 0.8, 0.7, 0.8, 0.8])          # under-covers
    b = base.assign(crps=[0.2] * 6, coverage90=[0.95, 0.9, 0.9, 0.85, 0.95, 0.9])       # nearest 0.9
    return runs, {"a": a, "b": b, "c": base}


def test_the_leaderboard_ranks_by_crps_and_by_coverage_with_empty_cells_without_a_distribution() -> None:
    from copacc.evaluate.leaderboard import build_board, decomposes, to_markdown
    runs, preds = _runs_and_predictions()
    assert decomposes("test/all/coverage90") and decomposes("test/override/crps")
    b = build_board(runs, preds, ["test/all/crps", "test/all/coverage90", "test/all/mse"], reference="gpr", n_boot=200)
    t = b.table.set_index("label")
    assert t.loc["hybrid", "test/all/crps rank"] == 1.0 and t.loc["gpr", "test/all/crps rank"] == 2.0
    assert pd.isna(t.loc["point", "test/all/crps"]) and pd.isna(t.loc["point", "test/all/coverage90"])
    assert t.loc["point", "test/all/mse"] == 3.5                         # its point metrics are all there
    assert any("point has no predictive distribution" in n for n in b.notes)
    assert b.table["label"].tolist()[:2] == ["hybrid", "gpr"]
    md = to_markdown(b)
    assert "coverage90 (nearest 0.9 is better)" in md and "| point | 1 | – | – |" in md
    cov = build_board(runs, preds, ["test/all/coverage90"], reference="gpr", n_boot=200).table
    assert cov["label"].tolist()[:2] == ["hybrid", "gpr"]                # 0.908 before 0.783


def test_a_missing_point_metric_column_is_still_an_error() -> None:
    from copacc.evaluate.leaderboard import build_board
    runs, preds = _runs_and_predictions()
    with pytest.raises(KeyError, match="no column 'dtw'"):
        build_board(runs, preds, ["test/all/dtw"], n_boot=50)
