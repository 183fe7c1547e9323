"""Leakage guards: spies on every stage record what each was fitted with, and every fit of a split must
be independent of that split's test events — K selection, clustering, scaling, the classifier, the
decoder, the CV re-clustering, SHAP (on the test events only) and the test labels (from training
information).

Two oracles. Row identity: the rows a stage saw are disjoint from the test events' rows (a copy of a row
is the same row). Event identity (:func:`test_no_fit_of_a_split_depends_on_its_test_events`): the same
protocol run again with the split's test events — found by their (trip, event) ids — replaced by other
values must feed every fit of that split the very same bytes. The first cannot see a transform applied
before the fit (standardising the contexts on all events changes every row); the second can.

Each test here failed on a mutated protocol (K chosen on all events; the classifier CV reusing the
training part's labels instead of re-clustering each fold; SHAP on the training events; the contexts
standardised on all events before each fit): see docs/testing.md.
"""

from __future__ import annotations

import hashlib
from collections import defaultdict

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier
from sklearn.preprocessing import StandardScaler

import copacc.evaluate.protocol as proto
from copacc.evaluate.protocol import ProtocolConfig, run_protocol
from copacc.zoo.clustering import AgglomerativeClusterer
from copacc.zoo.decoders import RidgeDecoder
from copacc.zoo.end_to_end import RidgeProfile
from copacc.zoo.k_selection import SilhouetteStability
from copacc.zoo.pipeline import HybridProfilePredictor

#: (stage, current split or None, frozenset of row keys) per recorded fit
LOG: list[tuple[str, object, frozenset]] = []
#: (stage, (repeat, fold) of the current split or None, digest of the exact array) per recorded fit
RAW: list[tuple[str, object, str]] = []
_CURRENT: list[object] = [None]


def _rows(M: np.ndarray) -> frozenset:
    """The rows of ``M`` as hashable keys (rounded: a copy of a row is the same row)."""
    return frozenset(r.tobytes() for r in np.ascontiguousarray(np.round(np.asarray(M, float), 9)))


def _record(stage: str, M: np.ndarray) -> None:
    sp = _CURRENT[0]
    LOG.append((stage, sp, _rows(np.asarray(M, float))))
    exact = np.ascontiguousarray(np.asarray(M, float))
    RAW.append((stage, None if sp is None else (sp.repeat, sp.fold),
                hashlib.sha256(exact.tobytes() + str(exact.shape).encode()).hexdigest()))


class SpyWard(AgglomerativeClusterer):
    def fit(self, A, y=None):
        _record("cluster", A)
        return super().fit(A, y)


class SpyStability(SilhouetteStability):
    def select(self, A):
        _record("k_selection", A)
        return super().select(A)


class SpyForest(RandomForestClassifier):
    def fit(self, X, y, sample_weight=None):
        _record("classifier", X)
        return super().fit(X, y, sample_weight)


class SpyRidgeDecoder(RidgeDecoder):
    def fit(self, X, y, labels=None):
        _record("decoder", X)
        return super().fit(X, y, labels=labels)


class SpyRidgeProfile(RidgeProfile):
    def fit(self, X, y, **kw):
        _record("end_to_end", X)
        return super().fit(X, y, **kw)


def _hybrid() -> HybridProfilePredictor:
    return HybridProfilePredictor(SpyWard(), SpyStability(k_min=2, k_max=5), SpyForest(n_estimators=25, random_state=0),
                                  SpyRidgeDecoder())


@pytest.fixture
def spies(monkeypatch):
    """Clear the log; mark which split each fit belongs to; spy on every StandardScaler and on SHAP."""
    LOG.clear()
    RAW.clear()
    orig_fp, orig_scaler, orig_shap = proto._fit_predict, StandardScaler.fit, proto.shap_importance

    def fit_predict(model, data, sp, *a, **k):
        _CURRENT[0] = sp
        try:
            return orig_fp(model, data, sp, *a, **k)
        finally:
            _CURRENT[0] = None

    def scaler_fit(self, X, y=None, sample_weight=None):
        _record("scaler", X)
        return orig_scaler(self, X, y, sample_weight)

    def shap(clf, X, names):
        _record("shap", X)
        return orig_shap(clf, X, names)

    monkeypatch.setattr(proto, "_fit_predict", fit_predict)
    monkeypatch.setattr(StandardScaler, "fit", scaler_fit)
    monkeypatch.setattr(proto, "shap_importance", shap)
    yield LOG
    LOG.clear()
    RAW.clear()


def _train_modes(es):
    return es.subset(np.isin(es.mode, ["manual", "override"]))


def _assert_no_fit_sees_its_test_events(log, data, res, stages) -> None:
    X_rows, A_rows = data.contexts, data.profiles
    split_of = {}
    for stage, sp, rows in log:
        if stage not in stages:
            continue
        if sp is None:           # the refit on all events (cv) or the classifier CV (paper): checked apart
            continue
        M = A_rows if stage in ("cluster", "k_selection") else X_rows
        test_rows = _rows(M[sp.test])
        assert rows.isdisjoint(test_rows), f"{stage} of split r{sp.repeat}f{sp.fold} saw {len(rows & test_rows)} " \
                                           f"of its test events"
        split_of.setdefault(id(sp), set()).add(stage)
    return split_of


def test_paper_protocol_fits_every_stage_on_the_training_part_only(small_es, spies) -> None:
    es, _ = small_es
    data = _train_modes(es)
    res = run_protocol(es, _hybrid(), ProtocolConfig(), seed=0)
    sp = proto.paper_split(data.mode, 0.2, 0)[0]
    test_X, test_A = _rows(data.contexts[sp.test]), _rows(data.profiles[sp.test])
    train_A = _rows(data.profiles[sp.train])
    assert {s for s, _, _ in spies} >= {"k_selection", "cluster", "classifier", "decoder", "scaler", "shap"}
    for stage, _, rows in spies:
        test = test_A if stage in ("cluster", "k_selection") else test_X
        if stage == "shap":          # SHAP is computed on exactly the test events
            assert rows == test_X, "SHAP must explain the test events, not the training ones"
        else:
            assert rows.isdisjoint(test), f"{stage} was fitted with {len(rows & test)} test event(s)"
    # K is chosen on the training part: every K-selection call saw exactly the training profiles
    assert all(rows == train_A for s, _, rows in spies if s == "k_selection")
    # the classifier CV inside the training part re-clusters each fold: n_folds clusterings that each
    # leave out one fold, and together leave out every training event exactly once
    nested = [rows for s, cur, rows in spies if s == "cluster" and cur is None]
    assert len(nested) == 5, "the classifier's CV must re-cluster each of its folds"
    left_out = [train_A - rows for rows in nested]
    assert all(len(lo) > 0 and rows < train_A for lo, rows in zip(left_out, nested))
    assert frozenset().union(*left_out) == train_A and sum(len(lo) for lo in left_out) == len(train_A)
    assert res.metrics["test/all/n_events"] == len(sp.test)


def test_cv_protocol_fits_every_split_without_its_test_fold(small_es, spies) -> None:
    es, _ = small_es
    data = _train_modes(es)
    cfg = ProtocolConfig(name="cv", n_folds=3, n_repeats=2)
    res = run_protocol(es, _hybrid(), cfg, seed=1)
    seen = _assert_no_fit_sees_its_test_events(spies, data, res,
                                               {"k_selection", "cluster", "classifier", "decoder", "scaler"})
    assert len(seen) == 6 and all(v >= {"k_selection", "cluster", "classifier", "decoder", "scaler"}
                                  for v in seen.values())
    # SHAP of each split: exactly that split's test events
    for stage, sp, rows in spies:
        if stage == "shap":
            assert rows == _rows(data.contexts[sp.test])
    # every event tested once per repeat
    counts = res.predictions.groupby(["repeat", "trip", "event"]).size()
    assert (counts == 1).all() and len(res.predictions) == 2 * data.n
    # the refit (the logged model) sees all events, after the splits
    last = [rows for s, sp, rows in spies if s == "decoder" and sp is None]
    assert last and last[-1] == _rows(data.contexts)


def test_end_to_end_models_are_fitted_without_their_test_fold(small_es, spies) -> None:
    es, _ = small_es
    data = _train_modes(es)
    run_protocol(es, SpyRidgeProfile(), ProtocolConfig(name="cv", n_folds=4, n_repeats=1), seed=0)
    seen = _assert_no_fit_sees_its_test_events(spies, data, None, {"end_to_end", "scaler"})
    assert len(seen) == 4 and all("end_to_end" in v for v in seen.values())


def test_cluster_scope_all_is_the_labelled_exception(small_es, spies) -> None:
    """With cluster_scope=all (the paper's likely practice) K and clusters come from all events: the
    spies see the test events, which is exactly why the option is labelled in every run."""
    es, _ = small_es
    data = _train_modes(es)
    run_protocol(es, _hybrid(), ProtocolConfig(cluster_scope="all"), seed=0)
    sp = proto.paper_split(data.mode, 0.2, 0)[0]
    k_rows = [rows for s, _, rows in spies if s == "k_selection"]
    assert k_rows and not k_rows[0].isdisjoint(_rows(data.profiles[sp.test]))


def _perturbed(es, ids: set[tuple[str, object]]):
    """A copy of ``es`` whose events ``ids`` ((trip, event) pairs) carry other contexts and profiles (still
    finite and in range: scaled and shifted; the profile reversed in time)."""
    out = es.subset(np.arange(es.n))
    sel = np.array([(t, e) in ids for t, e in zip(out.trip, out.event)])
    assert sel.sum() == len(ids)
    out.contexts[sel] = out.contexts[sel] * 1.5 + 0.25
    out.profiles[sel] = out.profiles[sel][:, ::-1] * 1.3
    return out


def _fit_inputs(es, model_factory, cfg: ProtocolConfig) -> tuple[dict[object, list[tuple[str, str]]], list]:
    """Run the protocol; per split ((repeat, fold)): the (stage, digest) of every fit in order; the splits."""
    LOG.clear()
    RAW.clear()
    run_protocol(es, model_factory(), cfg, seed=0)
    per: dict[object, list[tuple[str, str]]] = defaultdict(list)
    for stage, key, digest in RAW:
        if key is not None and stage != "shap":       # SHAP explains the test events: checked above
            per[key].append((stage, digest))
    splits = list({(sp.repeat, sp.fold): sp for _, sp, _ in LOG if sp is not None}.values())
    return per, splits


@pytest.mark.parametrize("model, cfg", [
    (_hybrid, ProtocolConfig()),
    (_hybrid, ProtocolConfig(name="cv", n_folds=3, n_repeats=1)),
    (SpyRidgeProfile, ProtocolConfig(name="cv", n_folds=3, n_repeats=1)),
], ids=["hybrid-paper", "hybrid-cv", "ridge-cv"])
def test_no_fit_of_a_split_depends_on_its_test_events(small_es, spies, model, cfg) -> None:
    """Event identity: for each split, the protocol run again with that split's test events (by id) given
    other values feeds every fit of the split the same bytes — whatever transform comes before the fit."""
    es, _ = small_es
    data = _train_modes(es)
    base, splits = _fit_inputs(es, model, cfg)
    assert splits and all(base[(sp.repeat, sp.fold)] for sp in splits)
    for sp in splits:
        ids = set(zip(data.trip[sp.test], data.event[sp.test]))
        now, _ = _fit_inputs(_perturbed(es, ids), model, cfg)
        key = (sp.repeat, sp.fold)
        changed = [st for (st, a), (_, b) in zip(base[key], now[key]) if a != b]
        assert len(now[key]) == len(base[key]) and not changed, \
            f"split r{sp.repeat}f{sp.fold}: {sorted(set(changed))} fitted on data that depend on its test events"


def test_grouped_cv_never_splits_a_trip(small_es) -> None:
    es, _ = small_es
    data = _train_modes(es)
    fake_trips = np.array([f"g{i % 7}" for i in range(data.n)])
    splits = proto.cv_splits(data.mode, 3, 2, seed=0, groups=fake_trips)
    for sp in splits:
        assert set(fake_trips[sp.train]).isdisjoint(fake_trips[sp.test])
    with pytest.raises(ValueError, match="2 group.*fewer than protocol.n_folds = 5"):
        proto.cv_splits(data.mode, 5, 1, seed=0, groups=data.trip)
