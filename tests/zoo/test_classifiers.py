"""Classifiers of the hybrid (conf/model/classifier/, copacc.zoo.classifiers): every config fits and
predicts three clusters; the standardising wrappers; the raw-window ROCKET classifier (shape-only
classes, NaN gaps, input errors, pickling); scikit-learn's estimator checks on the wrappers."""

from __future__ import annotations

import inspect
import pickle

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import check_estimator
from threadpoolctl import threadpool_limits

from copacc.zoo.base import input_kind
from copacc.zoo.classifiers import ScaledKNeighborsClassifier, ScaledLogisticRegression
from copacc.zoo.window_classifiers import WindowRocketClassifier, fill_window_gaps
from tests.conftest import ROOT

CONFIGS = sorted((ROOT / "conf" / "model" / "classifier").glob("*.yaml"))
FAST_ROCKET = dict(n_kernels=336, random_state=0)          # 4 x 84 kernels: fast, still separable


def _features(n: int = 60, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """11 features in mixed units; the class (0..2) follows features 0 and 3."""
    rng = np.random.default_rng(seed)
    y = np.arange(n) % 3
    X = rng.normal(size=(n, 11)) * np.geomspace(0.01, 100.0, 11)
    X[:, 0] += 3.0 * y * 0.01
    X[:, 3] += 3.0 * (y == 2) * np.geomspace(0.01, 100.0, 11)[3]
    return X, y


def _windows(n: int = 45, T: int = 60, n_classes: int = 3, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(n, 8, T) windows whose classes differ only in the *shape* of the throttle (channel 5).

    Class 0: flat throttle at 0.5; class 1: a ramp 0 -> 1; class 2: a ramp 1 -> 0 — the same mean,
    so a per-channel mean or SD does not separate them. The target channels (6, 7) have a leading
    NaN stretch of random length (no radar target yet), an interior gap, and one event has an
    all-NaN target channel.
    """
    rng = np.random.default_rng(seed)
    y = np.arange(n) % n_classes
    t = np.linspace(0.0, 1.0, T)
    W = rng.normal(scale=0.05, size=(n, 8, T))
    shapes = np.stack([np.full(T, 0.5), t, 1.0 - t])                      # (3, T), each of mean 0.5
    W[:, 5] += shapes[y]
    W[:, 6] += 50.0
    for i in range(n):
        W[i, 6:8, : rng.integers(0, T // 2)] = np.nan                     # leading: no target yet
        W[i, 6:8, T // 2 + 2: T // 2 + 5] = np.nan                        # an interior gap
    W[3, 7] = np.nan                                                      # all-NaN channel
    return W, y


# ------------------------------------------------------------------------------------------ configs

#: configs whose first fit compiles numba kernels (sktime's MiniRocket: ~40 s a fresh process): slow tier
_JIT_CONFIGS = {"minirocket"}


@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("path", [pytest.param(p, marks=pytest.mark.slow) if p.stem in _JIT_CONFIGS else p
                                  for p in CONFIGS], ids=lambda p: p.stem)
def test_every_config_instantiates_fits_and_predicts_three_clusters(path) -> None:
    cfg = OmegaConf.create({"seed": 3, "classifier": OmegaConf.load(path)})
    clf = instantiate(cfg.classifier)
    keys = set(OmegaConf.to_container(cfg.classifier)) - {"_target_", "_convert_"}
    params = clf.get_params()
    assert keys <= set(params) and all(params[k] == cfg.classifier[k] for k in keys)
    if type(clf).__module__.startswith("copacc."):                        # exactly the constructor's args
        assert keys == set(inspect.signature(type(clf)).parameters)
    if "random_state" in keys:
        assert params["random_state"] == 3
    if input_kind(clf) == "windows":
        clf.set_params(n_kernels=336)
        data, y = _windows(n=30)
    else:
        data, y = _features()
    with threadpool_limits(1):                  # OpenMP (histogram boosting) is slow on tiny data
        fitted = clone(clf).fit(data, y)
    pred = fitted.predict(data[:9])
    assert pred.shape == (9,) and set(np.unique(pred)) <= {0, 1, 2}
    proba = fitted.predict_proba(data[:9])
    assert proba.shape == (9, 3)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, rtol=1e-5)
    assert np.mean(fitted.predict(data) == y) > 0.8                        # learns the training data
    back = pickle.loads(pickle.dumps(fitted))
    np.testing.assert_array_equal(back.predict(data[:9]), pred)


# ----------------------------------------------------------------------------- standardising wrappers

@pytest.mark.parametrize("cls", [ScaledLogisticRegression, ScaledKNeighborsClassifier])
def test_wrappers_standardise_flat_params_and_units_do_not_matter(cls) -> None:
    X, y = _features(seed=1)
    clf = cls().fit(X, y)
    assert set(clf.get_params()) == set(inspect.signature(cls).parameters)   # flat: no steps__ names
    rescaled = X * np.geomspace(1e3, 1e-3, 11)                             # other units, same information
    np.testing.assert_array_equal(cls().fit(rescaled, y).predict(rescaled), clf.predict(X))
    assert clf.n_features_in_ == 11 and clf.classes_.tolist() == [0, 1, 2]
    with pytest.raises(ValueError, match="X has 10 features, but .* is expecting 11"):
        clf.predict(X[:, :10])


def test_logistic_wrapper_is_balanced_and_reports_iterations() -> None:
    X, y = _features()
    clf = ScaledLogisticRegression().fit(X, y)
    assert clf.get_params() == {"C": 1.0, "max_iter": 1000, "class_weight": "balanced"}
    assert clf.n_iter_[0] >= 1 and clf.decision_function(X[:4]).shape == (4, 3)
    np.testing.assert_allclose(np.exp(clf.predict_log_proba(X[:4])), clf.predict_proba(X[:4]))


#: checks expected to fail, per wrapper class, with the reason (none at present)
EXPECTED_FAILED_CHECKS: dict[str, dict[str, str]] = {}


@pytest.mark.slow   # every check; the fast tier runs the contract checks through the registry (test_estimator_checks)
@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("clf", [ScaledLogisticRegression(), ScaledKNeighborsClassifier()],
                         ids=["logistic_regression", "knn"])
def test_sklearn_estimator_checks(clf) -> None:
    expected = EXPECTED_FAILED_CHECKS.get(type(clf).__name__, {})
    results = check_estimator(clf, on_fail=None, on_skip=None, expected_failed_checks=expected)
    failed = [(r["check_name"], repr(r["exception"])[:300]) for r in results if r["status"] == "failed"]
    assert not failed, failed


# ------------------------------------------------------------------------------ raw-window classifier

def test_fill_window_gaps_known_answer() -> None:
    nan = np.nan
    W = np.array([[[nan, 2.0, nan, nan, 5.0, nan], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [nan] * 6]], np.float32)
    out = fill_window_gaps(W, fill_value=-1.0)
    np.testing.assert_allclose(out, [[[2, 2, 3, 4, 5, 5], [1, 2, 3, 4, 5, 6], [-1] * 6]])
    assert np.isnan(W).sum() == 10 and out.dtype == np.float64            # input untouched


@pytest.mark.slow   # the first MiniRocket fit of a process compiles sktime's numba kernels (~40 s)
def test_window_classifier_separates_shape_only_classes_despite_nan_gaps() -> None:
    W, y = _windows(n=60, n_classes=2, seed=1)
    tr, te = np.arange(40), np.arange(40, 60)
    # the per-channel mean of the throttle does not tell the classes apart
    means = np.nanmean(W[:, 5], axis=1)
    assert abs(means[y == 0].mean() - means[y == 1].mean()) < 0.05
    clf = WindowRocketClassifier(**FAST_ROCKET).fit(W[tr], y[tr])
    assert input_kind(clf) == "windows" and clf.n_channels_in_ == 8 and clf.n_timepoints_in_ == 60
    assert np.mean(clf.predict(W[te]) == y[te]) >= 0.9
    proba = clf.predict_proba(W[te])
    assert proba.shape == (20, 2) and np.all(np.isfinite(proba))
    ridge = WindowRocketClassifier(head="ridge", **FAST_ROCKET).fit(W[tr], y[tr])
    assert np.mean(ridge.predict(W[te]) == y[te]) >= 0.9
    assert not hasattr(ridge, "predict_proba")                            # RidgeClassifierCV: no probabilities


@pytest.mark.slow   # a MiniRocket fit (numba)
def test_window_classifier_is_seeded_clonable_and_picklable() -> None:
    W, y = _windows(n=30)
    a = WindowRocketClassifier(**FAST_ROCKET).fit(W, y)
    b = clone(a).fit(W, y)
    np.testing.assert_allclose(a.predict_proba(W), b.predict_proba(W))
    back = pickle.loads(pickle.dumps(a))
    np.testing.assert_allclose(back.predict_proba(W), a.predict_proba(W))
    assert set(a.get_params()) == set(inspect.signature(WindowRocketClassifier).parameters)
    assert not hasattr(a, "transform")                                    # not mistaken for a transformer


def test_window_classifier_input_errors() -> None:
    W, y = _windows(n=30)
    clf = WindowRocketClassifier(**FAST_ROCKET)
    with pytest.raises(ValueError, match=r"needs the EventSet's context windows W of shape \(N, C, T\).*2-D"):
        clf.fit(W[:, :, 0], y)                                            # e.g. the 11 features by mistake
    with pytest.raises(NotFittedError):
        clf.predict(W)
    with pytest.raises(ValueError, match="at least 2 classes"):
        clf.fit(W, np.zeros(30, int))
    with pytest.raises(ValueError, match="one label per window"):
        clf.fit(W, y[:-1])
    with pytest.raises(ValueError, match="variant must be one of"):
        WindowRocketClassifier(variant="hydra").fit(W, y)
    with pytest.raises(ValueError, match="n_kernels must be an integer >= 84"):
        WindowRocketClassifier(n_kernels=10).fit(W, y)


@pytest.mark.slow   # a MiniRocket fit (numba)
def test_window_classifier_refuses_windows_of_another_shape() -> None:
    W, y = _windows(n=30)
    clf = WindowRocketClassifier(**FAST_ROCKET).fit(W, y)
    with pytest.raises(ValueError, match=r"\(C, T\) = \(8, 50\), but the classifier was fitted with \(8, 60\)"):
        clf.predict(W[:, :, :50])
    with pytest.raises(ValueError, match="2-D"):
        clf.predict_proba(W[:, 0])


def test_a_window_classifier_pickled_under_its_old_module_loads() -> None:
    """Models logged before the split name copacc.zoo.classifiers in their pickles; they load as the same class."""
    import pickle
    blob = pickle.dumps(WindowRocketClassifier(), protocol=0)      # text protocol: module names end in a newline
    old = blob.replace(b"ccopacc.zoo.window_classifiers\nWindowRocketClassifier\n",
                       b"ccopacc.zoo.classifiers\nWindowRocketClassifier\n")
    assert old != blob and type(pickle.loads(old)) is WindowRocketClassifier
