"""The paper protocol: determinism, leakage and bad input on the small twin; K, clusters vs intents, the
decoder's gain and the SHAP ranking (calibrated figures) on the default twin, in the slow tier."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from copacc.evaluate.protocol import ProtocolConfig, run_protocol
from tests.conftest import ROOT


def _paper(overrides: list[str] | None = None):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", overrides=["experiment=paper", *(overrides or [])])
    return instantiate(cfg.model), instantiate(cfg.protocol)


def _intents(ds, es) -> np.ndarray:
    ev = ds.events.set_index(["trip", "event"])
    return ev.loc[pd.MultiIndex.from_arrays([es.trip, es.event]), "intent"].to_numpy()


@pytest.fixture(scope="module")
def paper_run(default_ds, default_es):
    es, _ = default_es
    model, pcfg = _paper()
    return run_protocol(es, model, pcfg, seed=0, truth_intent=_intents(default_ds, es))


@pytest.mark.slow   # calibrated on the default twin
def test_k_selection_finds_the_twin_s_intents_on_all_events(default_ds, default_es) -> None:
    es, _ = default_es
    model, pcfg = _paper(["protocol.cluster_scope=all", "model/decoder=none"])
    res = run_protocol(es, model, pcfg, seed=0, truth_intent=_intents(default_ds, es))
    assert res.metrics["hybrid/train/k"] == 3
    assert res.metrics["hybrid/train/silhouette_k2"] > res.metrics["hybrid/train/silhouette_k3"]   # the plateau shape
    assert not hasattr(model.k_selection, "scores_")          # the caller's K selector is left unfitted
    # the context hides part of the intent (latent urgency) and intents differ in shape: the clusters
    # recover them less than on the old twin (ARI 0.897, accuracy > 0.8 there)
    assert res.metrics["hybrid/train/ari_intent"] > 0.55         # measured 0.661
    assert res.metrics["hybrid/test/all/accuracy"] > 0.7         # measured 0.793


@pytest.mark.slow   # calibrated on the default twin
def test_decoder_lowers_the_test_error_below_centroid_only(paper_run) -> None:
    m = paper_run.metrics
    assert m["test/override/mse"] < m["hybrid/test/override/centroid_mse"]
    assert m["test/all/mse"] < m["hybrid/test/all/centroid_mse"]
    assert m["test/override/n_events"] >= 5


def test_same_seed_gives_identical_results(small_ds, small_es) -> None:
    es, _ = small_es
    quick = ["model.decoder.max_epochs=8", "model.classifier.n_estimators=40"]     # the paper's stages, shorter
    runs = [run_protocol(es, *_paper(quick), seed=0, truth_intent=_intents(small_ds, es)) for _ in range(2)]
    assert runs[0].metrics == runs[1].metrics
    np.testing.assert_array_equal(runs[0].test_profiles["prediction"], runs[1].test_profiles["prediction"])


def test_training_sees_no_test_event(small_es, monkeypatch) -> None:
    """A test that would fail if augmentation (or any fit) touched test data."""
    import copacc.zoo.cnn_decoder as dec

    es, _ = small_es
    seen: list[np.ndarray] = []
    orig = dec.augment_residuals

    def spy(R, *a, **k):
        seen.append(np.array(R, copy=True))
        return orig(R, *a, **k)

    monkeypatch.setattr(dec, "augment_residuals", spy)
    model, pcfg = _paper(["model.decoder.max_epochs=8", "model.classifier.n_estimators=40"])
    res = run_protocol(es, model, pcfg, seed=0)
    assert seen, "the decoder did not augment at all"
    test_resid = res.test_profiles["true"] - res.model.centroids_[res.predictions["cluster_true"].to_numpy()]
    for R in seen:
        d = np.abs(R[:, None, :] - test_resid[None]).max(axis=2)     # (rows, test events)
        assert d.min() > 1e-9, "a test event's residual reached the augmentation"
    assert set(zip(res.test.trip, res.test.event)).isdisjoint(zip(res.train.trip, res.train.event))


KINEMATIC = {"ego_speed", "rel_speed", "distance", "speed_deficit", "time_headway", "inverse_ttc"}


@pytest.mark.slow   # calibrated on the default twin
def test_shap_ranks_speed_deficit_and_ego_speed_first(paper_run) -> None:
    """The twin's intent is a function of the speed deficit (and the headway), plus a latent part the
    context does not show; ego speed carries the deficit (deficit = desired - ego speed). On the test
    events (measured, seed 0: speed deficit 43 %, ego speed 14 %, the six kinematic features 71 % of
    the total; the behavioural style features share the rest)."""
    imp = paper_run.shap_importance.set_index("feature")["mean_abs_shap"]
    share = imp / imp.sum()
    assert list(share.index[:2]) == ["speed_deficit", "ego_speed"]      # the paper's finding
    assert share["speed_deficit"] > 0.3 and share[sorted(KINEMATIC)].sum() > 0.6
    assert len(share) == 11 and paper_run.shap_importance["n_events"].iloc[0] == len(paper_run.test.trip)


def test_protocol_bad_input(small_es) -> None:
    es, _ = small_es
    model, pcfg = _paper(["model/decoder=none"])
    tiny = es.subset(np.flatnonzero(np.isin(es.mode, ["manual", "override"]))[:8])
    with pytest.raises(ValueError, match="too few"):
        run_protocol(tiny, model, pcfg)
    with pytest.raises(ValueError, match="no event of modes"):
        run_protocol(es.subset(es.mode == "forced_acc"), model, pcfg)
    with pytest.raises(ValueError, match="cluster_scope"):
        ProtocolConfig(cluster_scope="everything")
    # a class too small for stratified folds: a clear error before any fold is fitted
    model3, _ = _paper(["model/decoder=none", "model/k_selection=fixed", "model.k_selection.k=3"])
    with pytest.raises(ValueError, match=r"cross-validation of the classifier: the smallest class .* needs at least 20"):
        run_protocol(es, model3, ProtocolConfig(n_folds=20), seed=0)


@pytest.mark.slow  # 15 fits: the slow suite
def test_cv_protocol_tests_every_event_once_per_repeat_and_logs_their_mean(default_es) -> None:
    es, _ = default_es
    model, _ = _paper(["model/decoder=none"])
    cfg = ProtocolConfig(name="cv", n_folds=5, n_repeats=2)
    res = run_protocol(es, model, cfg, seed=3)
    n = int(np.isin(es.mode, ["manual", "override"]).sum())
    pred = res.predictions
    assert len(pred) == 2 * n and (pred.groupby(["repeat", "trip", "event"]).size() == 1).all()
    assert sorted(pred["fold"].unique()) == list(range(5)) and len(res.folds) == 10
    # the logged metric is the mean over every (event, repeat), and the per-subset means agree
    assert res.metrics["test/all/mse"] == pytest.approx(pred["mse"].mean())
    ovr = pred["mode"] == "override"
    assert res.metrics["test/override/mse"] == pytest.approx(pred.loc[ovr, "mse"].mean())
    assert res.metrics["test/all/n_events"] == 2 * n and res.metrics["test/manual/n_events"] == (~ovr).sum()
    assert res.metrics["hybrid/test/override/centroid_mse"] == pytest.approx(pred.loc[ovr, "centroid_mse"].mean())
    # the repeats shuffle differently; the logged model is refitted on all events
    f0 = pred[pred["repeat"] == 0].set_index(["trip", "event"])["fold"]
    f1 = pred[pred["repeat"] == 1].set_index(["trip", "event"])["fold"].loc[f0.index]
    assert (f0 != f1).mean() > 0.5
    assert len(res.model.labels_) == n and res.train.n == n
    # same seed: identical; another seed: other folds
    again = run_protocol(es, model, cfg, seed=3)
    assert again.metrics == res.metrics
    other = run_protocol(es, model, ProtocolConfig(name="cv", n_folds=5, n_repeats=1), seed=4)
    g = other.predictions.set_index(["trip", "event"])["fold"].loc[f0.index]
    assert (g != f0).mean() > 0.5


def test_protocol_config_names_the_bad_key() -> None:
    for kw, key in [({"name": "kfold"}, "protocol.name"), ({"n_repeats": 0}, "protocol.n_repeats"),
                    ({"group_by": "day"}, "protocol.group_by"), ({"n_overlays": -1}, "protocol.n_overlays")]:
        with pytest.raises(ValueError, match=rf"{key} = .* is invalid: expected"):
            ProtocolConfig(**kw)
    with pytest.raises(ValueError, match="group_by = 'trip' needs protocol.name = cv"):
        ProtocolConfig(group_by="trip")
