"""The protocol with any ProfilePredictor: same metric keys for all (small twin); the regression-to-the-mean
effect and the window classifier's accuracy (the default twin, slow)."""

from __future__ import annotations

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from copacc.data.profiles import descriptors
from copacc.evaluate.metrics import PROFILE_METRICS
from copacc.evaluate.protocol import run_protocol
from tests.conftest import ROOT

SHARED = {f"test/{s}/{m}" for s in ("all", "override") for m in PROFILE_METRICS}


def _build(overrides: list[str]):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", overrides=overrides)
    return instantiate(cfg.model), instantiate(cfg.protocol)


@pytest.fixture(scope="module")
def mean_run(small_es):
    model, pcfg = _build(["model=mean"])
    return run_protocol(small_es[0], model, pcfg, seed=0)


@pytest.fixture(scope="module")
def oracle_run(small_es):
    model, pcfg = _build(["experiment=ablation/oracle_labels", "model/decoder=none", "model/k_selection=fixed",
                          "model.k_selection.k=3", "model.classifier.n_estimators=40"])
    return run_protocol(small_es[0], model, pcfg, seed=0)


def _peaks(A: np.ndarray, dur: np.ndarray) -> np.ndarray:
    return np.array([descriptors(a, d)["peak_accel"] for a, d in zip(A, dur)])


@pytest.fixture(scope="module")
def peaks(default_es):
    """True and predicted peak accelerations of the same 20 % test events, per model."""
    out = {}
    for ov in ("model=mean", "model=ridge", "model=gpr", "model=mlp", "experiment=paper"):
        model, pcfg = _build([ov])
        r = run_protocol(default_es[0], model, pcfg, seed=0)
        dur = r.test.durations_s
        out[ov.split("=")[1]] = (_peaks(r.test_profiles["true"], dur), _peaks(r.test_profiles["prediction"], dur))
    return out


@pytest.mark.slow  # minutes of fitting: the slow suite
def test_regression_to_the_mean_is_measurable(peaks) -> None:
    """End-to-end regressors shrink the spread of the peaks towards the mean; the hybrid, predicting
    with its classifier's labels (not oracle ones), keeps it, and its distribution of peaks is the
    closest to the true one. Measured on seed 0 (spread ratio; Wasserstein-1 distance to the true
    peaks, m/s²): mean 0 / 0.53, ridge 0.70 / 0.25, GPR 0.85 / 0.24, MLP 0.71 / 0.26, hybrid 0.96 / 0.15."""
    from scipy.stats import wasserstein_distance
    spread = {m: np.std(p) / np.std(t) for m, (t, p) in peaks.items()}
    w1 = {m: wasserstein_distance(t, p) for m, (t, p) in peaks.items()}
    assert spread["mean"] < 1e-9                                       # one profile for every event
    for m in ("ridge", "gpr", "mlp"):
        assert 0.3 < spread[m] < 0.9 and spread["paper"] > spread[m], (m, spread)
        assert w1["paper"] < 0.8 * w1[m], (m, w1)
    assert 0.9 < spread["paper"] < 1.1 and w1["mean"] > 2 * w1["paper"]


def test_every_model_logs_the_same_profile_metric_keys(mean_run, oracle_run) -> None:
    shared_mean = {k for k in mean_run.metrics if k in SHARED}
    assert shared_mean == SHARED
    assert SHARED <= set(oracle_run.metrics)
    assert not any("accuracy" in k or "centroid_" in k for k in mean_run.metrics)   # no classifier, no such keys
    assert {"hybrid/test/all/accuracy", "hybrid/test/override/oracle_mse", "hybrid/test/override/centroid_mse"} <= set(oracle_run.metrics)


def test_oracle_labels_make_the_main_prediction_the_oracle_one(oracle_run) -> None:
    m = oracle_run.metrics
    for name in PROFILE_METRICS:
        assert m[f"test/all/{name}"] == pytest.approx(m[f"hybrid/test/all/oracle_{name}"])
    # the true test cluster is the nearest training centroid, so with no decoder it never loses to ŷ
    assert m["test/all/mse"] <= m["hybrid/test/all/centroid_mse"] + 1e-12


@pytest.mark.parametrize("name", ["ridge", "knn", "gmr"])
def test_end_to_end_models_run_the_protocol_deterministically(small_es, name: str) -> None:
    model, pcfg = _build([f"model={name}"])
    a = run_protocol(small_es[0], model, pcfg, seed=1).metrics
    b = run_protocol(small_es[0], model, pcfg, seed=1).metrics
    assert a == b and SHARED <= set(a)
    assert np.isfinite([a[k] for k in SHARED if "corr" not in k]).all()


def test_cluster_scope_all_is_ignored_with_a_warning_for_end_to_end_models(small_es, caplog) -> None:
    model, pcfg = _build(["model=mean", "protocol.cluster_scope=all"])
    res = run_protocol(small_es[0], model, pcfg, seed=0)
    assert "no effect" in caplog.text and "test/all/mse" in res.metrics


@pytest.mark.slow  # minutes of fitting: the slow suite
def test_raw_signal_classifier_gets_the_windows_through_the_protocol(default_es) -> None:
    from copacc.zoo.base import PackedInputs, pack_inputs
    model, pcfg = _build(["experiment=classifier/minirocket", "model/decoder=none", "model/k_selection=fixed",
                          "model.k_selection.k=3"])
    res = run_protocol(default_es[0], model, pcfg, seed=0)
    m = res.metrics
    # measured 0.586 / 0.491 (the old twin: > 0.5); three classes, so uniform guessing gives 1/3
    assert m["hybrid/test/all/accuracy"] > 0.4 and m["hybrid/cv/accuracy"] > 0.4
    assert res.shap_importance is None                                        # no SHAP on raw windows
    te = res.test
    direct = res.model.predict(te.contexts, windows=te.windows)
    packed = PackedInputs(res.model, te.contexts.shape[1], te.windows.shape[1:]).predict(
        pack_inputs(te.contexts, te.windows))
    np.testing.assert_array_equal(direct, packed)
    with pytest.raises(ValueError, match="windows"):
        res.model.predict(te.contexts)


@pytest.mark.slow  # minutes of fitting: the slow suite
def test_bic_selection_logs_bic_not_silhouette(default_es) -> None:
    # k_max 5: on the default twin BIC's k_max 8 picks K = 8 and a 3-event cluster, which the 5-fold CV refuses
    model, pcfg = _build(["experiment=ablation/bic", "model/decoder=none", "model.k_selection.k_max=5"])
    m = run_protocol(default_es[0], model, pcfg, seed=0).metrics
    assert any(k.startswith("hybrid/train/bic_k") for k in m)
    assert not any(k.startswith("hybrid/train/silhouette_k") for k in m)
