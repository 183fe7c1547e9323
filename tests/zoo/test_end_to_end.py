"""End-to-end baselines (copacc.zoo.end_to_end, copacc.zoo.mlp_profile): known answers, invariants,
determinism, early stopping, parameter errors, configs. Small problems only (the file runs in ~20 s)."""

from __future__ import annotations

import math
import pickle
import subprocess
import sys

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate
from sklearn.base import clone

from copacc.zoo.end_to_end import KnnProfile, MeanProfile, RidgeProfile
from copacc.zoo.mlp_profile import MlpProfile
from copacc.zoo.monitor import monitoring
from copacc.zoo.probabilistic import GmrProfile, GprProfile
from tests.conftest import ROOT

FAST_MLP = dict(hidden=(32,), max_epochs=60, patience=10, random_state=0)
ALL_FAST = [MeanProfile(), RidgeProfile(), KnnProfile(), GprProfile(n_components=3, random_state=0),
            GmrProfile(n_components=2, n_pca=3, random_state=0), MlpProfile(**FAST_MLP)]
IDS = [type(m).__name__ for m in ALL_FAST]
UNITS = np.array([3.0, 5.0, 30.0, 1.0, 2.0, 10.0, 0.5, 4.0, 8.0, 1.0, 2.0])   # m/s, m, s ... scales


def _realistic(N: int = 60, L: int = 100, seed: int = 0, noise: float = 0.05, n_test: int = 40):
    """Contexts (N, 11) in mixed units and smooth profiles (N, L) driven by them, plus a noise-free test set.

    Profile = 0.5 + linear function of the context on four smooth shapes + a Gaussian peak at 30 % of
    the manoeuvre for contexts with a large first feature (a "driver intent"), m/s².
    """
    rng = np.random.default_rng(seed)
    offset = np.arange(11) * 5.0
    t = np.linspace(0.0, 1.0, L)
    basis = np.stack([np.sin(np.pi * t), np.sin(2 * np.pi * t), np.exp(-((t - 0.3) / 0.1) ** 2), t])  # (4, L)
    W = rng.normal(size=(11, 4)) * 0.3

    def profiles(X: np.ndarray) -> np.ndarray:
        Z = (X - offset) / UNITS                                 # (n, 11) ~ standard normal
        c = Z @ W
        c[:, 2] += 1.5 * (Z[:, 0] > 0.5)
        return 0.5 + c @ basis

    X = rng.normal(size=(N, 11)) * UNITS + offset
    Xt = rng.normal(size=(n_test, 11)) * UNITS + offset
    return X, profiles(X) + noise * rng.normal(size=(N, L)), Xt, profiles(Xt)


def _rmse(P: np.ndarray, A: np.ndarray) -> float:
    return float(np.sqrt(np.mean((P - A) ** 2)))


# ----------------------------------------------------------------------------------------- all models

@pytest.mark.parametrize("model", ALL_FAST, ids=IDS)
def test_smoke_on_realistic_data(model) -> None:
    """Every model fits N = 60 events of 11 mixed-unit features and L = 100 points and gives finite
    (M, L) profiles; every model but the null one beats the null model on held-out contexts."""
    X, A, Xt, At = _realistic()
    P = clone(model).fit(X, A).predict(Xt)
    assert P.shape == (40, 100) and np.isfinite(P).all()
    if not isinstance(model, MeanProfile):
        assert _rmse(P, At) < _rmse(MeanProfile().fit(X, A).predict(Xt), At)


@pytest.mark.parametrize("model", ALL_FAST[:5], ids=IDS[:5])
def test_constant_profiles_are_predicted_exactly(model) -> None:
    """If every training profile is the same curve, every model predicts that curve (a zero-variance
    target must not break the standardisations or the PCA)."""
    X, _, Xt, _ = _realistic(N=30)
    curve = np.sin(np.linspace(0, np.pi, 100))
    P = clone(model).fit(X, np.tile(curve, (30, 1))).predict(Xt)
    np.testing.assert_allclose(P, np.tile(curve, (len(Xt), 1)), atol=1e-8)


@pytest.mark.parametrize("model", ALL_FAST, ids=IDS)
def test_pickle_roundtrip_predicts_the_same(model) -> None:
    X, A, Xt, _ = _realistic(N=30, L=20)
    m = clone(model).fit(X, A)
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(m)).predict(Xt), m.predict(Xt))


@pytest.mark.parametrize("model", ALL_FAST, ids=IDS)
def test_fixed_random_state_is_deterministic(model) -> None:
    X, A, Xt, _ = _realistic(N=30, L=20)
    np.testing.assert_array_equal(clone(model).fit(X, A).predict(Xt), clone(model).fit(X, A).predict(Xt))


@pytest.mark.parametrize("make, match", [
    (lambda: RidgeProfile(alpha=-1.0), r"alpha = -1\.0 is invalid: expected a number in \[0\.0, inf\)"),
    (lambda: KnnProfile(n_neighbors=0), r"n_neighbors = 0 is invalid: expected an integer >= 1"),
    (lambda: KnnProfile(n_neighbors=2.5), r"n_neighbors = 2\.5 is invalid"),
    (lambda: KnnProfile(weights="gaussian"), r"weights = 'gaussian' is invalid: expected one of"),
    (lambda: GprProfile(n_components=0), r"n_components = 0 is invalid: expected an integer >= 1"),
    (lambda: GprProfile(n_restarts_optimizer=-1), r"n_restarts_optimizer = -1 is invalid"),
    (lambda: GprProfile(random_state="zero"), r"random_state = 'zero' is invalid"),
    (lambda: GmrProfile(n_components=0), r"n_components = 0 is invalid"),
    (lambda: GmrProfile(n_pca=0), r"n_pca = 0 is invalid"),
    (lambda: GmrProfile(covariance_type="banded"), r"covariance_type = 'banded' is invalid"),
    (lambda: GmrProfile(reg_covar=0.0), r"reg_covar = 0\.0 is invalid: expected a number in \(0\.0, inf\)"),
    (lambda: MlpProfile(hidden=(64, 0)), r"hidden = \(64, 0\) is invalid"),
    (lambda: MlpProfile(lr=0.0), r"lr = 0\.0 is invalid"),
    (lambda: MlpProfile(weight_decay=-1e-4), r"weight_decay = -0\.0001 is invalid"),
    (lambda: MlpProfile(max_epochs=0), r"max_epochs = 0 is invalid"),
    (lambda: MlpProfile(batch_size=0), r"batch_size = 0 is invalid"),
    (lambda: MlpProfile(val_fraction=1.0), r"val_fraction = 1\.0 is invalid: expected a number in \[0\.0, 1\.0\)"),
    (lambda: MlpProfile(patience=0), r"patience = 0 is invalid"),
    (lambda: MlpProfile(n_threads=0), r"n_threads = 0 is invalid"),
])
def test_bad_parameters_raise_naming_the_parameter(make, match) -> None:
    est = make()                                                 # __init__ only stores
    X, A, _, _ = _realistic(N=10, L=5)
    with pytest.raises(ValueError, match=match):
        est.fit(X, A)


@pytest.mark.parametrize("name, cls", [("mean", MeanProfile), ("ridge", RidgeProfile), ("knn", KnnProfile),
                                       ("gpr", GprProfile), ("gmr", GmrProfile), ("mlp", MlpProfile)])
def test_config_instantiates_with_exactly_the_constructor_arguments(name: str, cls: type) -> None:
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="train", overrides=[f"model={name}", "seed=7"])
    keys = set(cfg.model) - {"_target_", "_convert_"}
    assert keys == set(cls().get_params())
    est = instantiate(cfg.model)
    assert type(est) is cls
    default = cls().get_params()
    for k, v in est.get_params().items():                        # the configs hold the defaults
        expected = 7 if k == "random_state" else default[k]
        assert (list(v) if isinstance(v, (list, tuple)) else v) == \
            (list(expected) if isinstance(expected, (list, tuple)) else expected), k


# ------------------------------------------------------------------------------------- known answers

def test_mean_profile_is_exactly_the_training_mean() -> None:
    rng = np.random.default_rng(3)
    X, A = rng.normal(size=(13, 4)), rng.normal(size=(13, 7))
    P = MeanProfile().fit(X, A).predict(rng.normal(size=(5, 4)) * 100)
    assert np.array_equal(P, np.tile(A.mean(axis=0), (5, 1)))


def test_ridge_without_penalty_recovers_an_exact_linear_map() -> None:
    rng = np.random.default_rng(1)
    X = rng.normal(size=(40, 5)) * [1.0, 10.0, 100.0, 0.1, 3.0] + [0, 50, -20, 1, 0]   # mixed units
    W, b = rng.normal(size=(5, 30)), rng.normal(size=30)
    Xt = rng.normal(size=(10, 5)) * 50
    P = RidgeProfile(alpha=1e-10).fit(X, X @ W + b).predict(Xt)
    np.testing.assert_allclose(P, Xt @ W + b, rtol=1e-6, atol=1e-6)


def test_ridge_penalty_shrinks_towards_the_mean() -> None:
    X, A, Xt, _ = _realistic(N=30, L=20)
    spread = [np.std(RidgeProfile(alpha=a).fit(X, A).predict(Xt), axis=0).mean() for a in (1e-3, 1e2, 1e6)]
    assert spread[0] > spread[1] > spread[2] and spread[2] < 1e-3


@pytest.mark.parametrize("weights", ["distance", "uniform"])
def test_knn_one_neighbour_reproduces_the_training_profiles(weights: str) -> None:
    X, A, _, _ = _realistic(N=30, L=20)
    np.testing.assert_array_equal(KnnProfile(n_neighbors=1, weights=weights).fit(X, A).predict(X), A)


def test_knn_clips_neighbours_to_n_and_uniform_then_gives_the_mean() -> None:
    X, A, Xt, _ = _realistic(N=7, L=20)
    knn = KnnProfile(n_neighbors=50, weights="uniform").fit(X, A)
    assert knn.n_neighbors_ == 7
    np.testing.assert_allclose(knn.predict(Xt), np.tile(A.mean(axis=0), (len(Xt), 1)), atol=1e-12)


def test_knn_standardises_the_context() -> None:
    """Feature 0 (in large units, e.g. metres) is irrelevant noise, feature 1 (small units) decides the
    profile: on raw distances the noise would pick the neighbours, on standardised ones it does not."""
    rng = np.random.default_rng(0)
    x1 = rng.uniform(-1, 1, size=200) * 0.01
    X = np.column_stack([rng.normal(size=200) * 0.2, x1])        # raw |noise| >> |x1|
    A = np.sign(x1)[:, None] * np.ones((1, 5))
    Xt = np.array([[0.0, 0.008], [0.0, -0.008]])
    P = KnnProfile(n_neighbors=5).fit(X, A).predict(Xt)
    np.testing.assert_array_equal(np.sign(P[:, 0]), [1.0, -1.0])


def test_gpr_beats_the_mean_on_a_smooth_function_and_ignores_an_irrelevant_feature() -> None:
    rng = np.random.default_rng(0)
    t = np.linspace(0, 1, 50)

    def f(X):
        return np.sin(X[:, :1]) * np.sin(np.pi * t) + 0.3 * X[:, 1:2] ** 2 * t

    X = rng.uniform(-2, 2, size=(60, 3)) * [1.0, 1.0, 100.0]
    Xt = rng.uniform(-2, 2, size=(50, 3)) * [1.0, 1.0, 100.0]
    gpr = GprProfile(n_components=4, random_state=0).fit(X, f(X) + 0.02 * rng.normal(size=(60, 50)))
    rmse = _rmse(gpr.predict(Xt), f(Xt))
    assert rmse < 0.1 * _rmse(MeanProfile().fit(X, f(X)).predict(Xt), f(Xt))
    ls = gpr.gprs_[0].kernel_.k1.k2.length_scale                 # ARD length scales of component 1
    assert ls[2] > 5 * max(ls[0], ls[1])                         # the irrelevant feature is switched off


def test_gpr_clips_components_to_min_n_l() -> None:
    X, A, _, _ = _realistic(N=6, L=20)
    assert GprProfile(n_components=50).fit(X, A).n_components_ == 6
    assert GprProfile(n_components=50).fit(X, A[:, :4]).n_components_ == 4


def _two_regimes(n: int, seed: int):
    """1-D context, two well-separated linear regimes (slope +1 left of 0, slope -1 right of 0 and
    offset 4): the profile amplitude is a tent function no single linear map can follow."""
    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.uniform(-4, -1, n // 2), rng.uniform(1, 4, n - n // 2)])[:, None]
    amp = np.where(x < 0, x + 2.0, 4.0 - x)                        # (n, 1)
    shape = np.sin(np.linspace(0, np.pi, 30))
    return x, amp * shape, shape


def test_gmr_beats_ridge_on_two_linear_regimes() -> None:
    x, A, shape = _two_regimes(200, 0)
    rng = np.random.default_rng(1)
    A = A + 0.02 * rng.normal(size=A.shape)
    xt, At, _ = _two_regimes(100, 2)
    gmr = _rmse(GmrProfile(n_components=2, n_pca=2, random_state=0).fit(x, A).predict(xt), At)
    ridge = _rmse(RidgeProfile(alpha=1e-6).fit(x, A).predict(xt), At)
    assert gmr < 0.2 * ridge and gmr < 0.05


def test_gmr_with_one_full_component_is_least_squares() -> None:
    """The conditional mean of one joint Gaussian is the least-squares regression line."""
    rng = np.random.default_rng(4)
    X = rng.normal(size=(80, 3)) * [1.0, 5.0, 0.2]
    basis = rng.normal(size=(2, 25))
    A = (X @ rng.normal(size=(3, 2)) + 0.1 * rng.normal(size=(80, 2))) @ basis   # rank 2
    Xt = rng.normal(size=(10, 3))
    gmr = GmrProfile(n_components=1, n_pca=2, reg_covar=1e-12, random_state=0).fit(X, A).predict(Xt)
    ols = RidgeProfile(alpha=1e-12).fit(X, A).predict(Xt)
    np.testing.assert_allclose(gmr, ols, atol=1e-7)


def test_gmr_weights_are_stable_far_from_the_data() -> None:
    """Contexts hundreds of standard deviations away underflow every N(x; μ_k, Σ_k) to 0 in linear
    space; in log space the weights still sum to one and the prediction stays finite."""
    x, A, _ = _two_regimes(100, 0)
    gmr = GmrProfile(n_components=2, n_pca=1, random_state=0).fit(x, A)
    far = np.array([[-1e3], [0.0], [1e3]])
    w = gmr.predict_weights(far)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    assert np.isfinite(gmr.predict(far)).all()
    assert not np.isnan(w).any()
    near = gmr.predict_weights([[-2.5], [2.5]])                  # inside each regime: one component each
    assert near.max(axis=1).min() > 0.99 and near[0].argmax() != near[1].argmax()


def test_gmr_clips_components_to_n_and_reports_an_impossible_fit() -> None:
    X, A, _, _ = _realistic(N=4, L=10)
    gmr = GmrProfile(n_components=10, n_pca=2, random_state=0).fit(X, A)
    assert gmr.n_components_ == 4 and np.isfinite(gmr.predict(X)).all()
    Xdup = np.repeat(X[:, :1], 3, axis=1)                         # collinear features: singular Σ
    with pytest.raises(ValueError, match=r"Gaussian mixture could not be fitted.*reg_covar"):
        GmrProfile(n_components=1, n_pca=2, reg_covar=1e-300, random_state=0).fit(Xdup, A)


def test_end_to_end_module_does_not_import_torch() -> None:
    code = "import sys, copacc.zoo.end_to_end; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"


# ---------------------------------------------------------------------------------------------- MLP

def test_mlp_same_seed_same_predictions_other_seed_differs_and_global_state_restored() -> None:
    X, A, Xt, _ = _realistic(N=40, L=20)
    torch.set_num_threads(1)
    torch.manual_seed(123)
    expected_next = torch.rand(1)
    torch.manual_seed(123)
    p1 = MlpProfile(**{**FAST_MLP, "max_epochs": 10}).fit(X, A).predict(Xt)
    assert torch.equal(torch.rand(1), expected_next)              # the global torch RNG is untouched
    assert torch.get_num_threads() == 1
    p2 = MlpProfile(**{**FAST_MLP, "max_epochs": 10}).fit(X, A).predict(Xt)
    p3 = MlpProfile(**{**FAST_MLP, "max_epochs": 10, "random_state": 1}).fit(X, A).predict(Xt)
    assert np.array_equal(p1, p2) and not np.allclose(p1, p3)


def test_mlp_reports_once_per_epoch_the_validation_loss() -> None:
    X, A, _, _ = _realistic(N=40, L=20)
    seen: list[tuple[int, float]] = []
    with monitoring(lambda step, value: seen.append((step, value))):
        m = MlpProfile(**FAST_MLP).fit(X, A)
    assert [s for s, _ in seen] == list(range(1, m.n_epochs_ + 1))
    assert [v for _, v in seen] == pytest.approx([v for _, v in m.history_])
    assert m.best_val_loss_ == pytest.approx(min(v for _, v in seen))


def test_mlp_stops_early_on_noise_and_keeps_the_best_weights() -> None:
    rng = np.random.default_rng(0)
    X, A = rng.normal(size=(60, 11)), rng.normal(size=(60, 20))   # no relation to learn
    seen: list[float] = []
    with monitoring(lambda step, value: seen.append(value)):
        m = MlpProfile(hidden=(64,), lr=1e-2, max_epochs=400, patience=10, random_state=0).fit(X, A)
    assert m.n_epochs_ < 400 and m.n_epochs_ == m.best_epoch_ + 10
    # the kept weights are those of the best epoch: recomputing the validation loss gives its value
    assert len(m.val_index_) == 12 and len(seen) == m.n_epochs_
    pred = m.predict(X[m.val_index_])
    val = float(np.mean(((pred - A[m.val_index_]) / m.a_scale_) ** 2))
    assert val == pytest.approx(seen[m.best_epoch_ - 1], rel=1e-9)


def test_mlp_learns_a_linear_map_better_than_the_mean() -> None:
    X, A, Xt, At = _realistic(N=60, L=50)
    m = MlpProfile(hidden=(32,), lr=3e-3, max_epochs=300, patience=30, random_state=0).fit(X, A)
    assert _rmse(m.predict(Xt), At) < 0.6 * _rmse(MeanProfile().fit(X, A).predict(Xt), At)


def test_mlp_too_few_events_trains_on_all_for_max_epochs() -> None:
    X, A, _, _ = _realistic(N=4, L=10)
    seen: list[float] = []
    with monitoring(lambda step, value: seen.append(value)):
        m = MlpProfile(hidden=(8,), max_epochs=7, patience=2, random_state=0).fit(X, A)
    assert m.n_epochs_ == m.best_epoch_ == 7 and len(m.val_index_) == 0 and len(m.train_index_) == 4
    assert math.isnan(m.best_val_loss_)
    assert seen == pytest.approx([tr for tr, _ in m.history_])    # the training loss is reported instead
