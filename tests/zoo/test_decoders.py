"""Residual decoders (copacc.zoo.decoders, copacc.zoo.cnn_decoder): the fit(X, R, labels) API,
known answers of the light decoders, the CNN's learning, determinism, augmentation hygiene, monitor
reports, input errors, soft-DTW, pickling, configs and scikit-learn's estimator checks.
Small problems only (the file runs in well under 40 s)."""

from __future__ import annotations

import inspect
import pickle
import subprocess
import sys

import cloudpickle
import numpy as np
import pytest
import torch
from hydra.utils import instantiate
from omegaconf import OmegaConf
from sklearn.base import clone
from sklearn.exceptions import NotFittedError
from sklearn.utils.estimator_checks import check_estimator

import copacc.zoo.cnn_decoder as decoders
from copacc.zoo.augment import augment_residuals
from copacc.zoo.cnn_decoder import Cnn1dDecoder
from copacc.zoo.decoders import CentroidDecoder, KnnDecoder, MlpDecoder, RidgeDecoder
from copacc.zoo.gp_decoder import GprDecoder
from copacc.zoo.monitor import monitoring
from copacc.zoo.soft_dtw import soft_dtw, soft_dtw_divergence
from tests.conftest import ROOT

FAST = dict(max_epochs=15, n_augment=1, patience=5)


@pytest.fixture(autouse=True, scope="module")
def _one_torch_thread():
    """One intra-op thread for these tiny networks (restored afterwards).

    The decoder leaves ``torch.set_num_threads`` alone; on a busy 2-core machine two OpenMP threads
    on batches of a few events run tens of times slower than one, so the test pins one thread.
    """
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


def _problem(N: int, L: int, F: int = 3, K: int = 2, seed: int = 0, noise: float = 0.0):
    """Contexts, labels and smooth residuals that depend on the context and the label (m/s^2)."""
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(N, F))
    lab = np.arange(N) % K
    t = np.linspace(0.0, 1.0, L)
    R = 0.05 * (X[:, :1] * np.sin(np.pi * t) + (lab[:, None] - (K - 1) / 2) * np.cos(2 * np.pi * t)
                + 0.5 * X[:, 1:2] * t)
    return X, lab, R + noise * rng.normal(size=R.shape)


def _hard_dtw(x: np.ndarray, y: np.ndarray) -> float:
    """Reference DTW with squared point-wise cost."""
    n, m = len(x), len(y)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            D[i, j] = (x[i - 1] - y[j - 1]) ** 2 + min(D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])
    return float(D[n, m])


# ------------------------------------------------------------------------------------- shapes, params

@pytest.mark.parametrize("L", [20, 100])
def test_output_shape(L: int) -> None:
    X, lab, R = _problem(12, L)
    dec = Cnn1dDecoder(max_epochs=3, n_augment=1).fit(X, R, lab)
    assert dec.predict(X[:5], lab[:5]).shape == (5, L)
    assert dec.predict(X[:0], lab[:0]).shape == (0, L)
    assert dec.L_ == L and dec.n_features_in_ == 3 and dec.n_classes_ == 2
    base = CentroidDecoder().fit(X, R, lab)
    assert base.L_ == L
    np.testing.assert_array_equal(base.predict(X[:5], lab[:5]), np.zeros((5, L)))


def test_clone_and_get_params_round_trip() -> None:
    params = dict(embedding_dim=4, hidden=64, channels=(16, 8, 4), kernel_size=3, lr=1e-3, weight_decay=0.0,
                  max_epochs=7, batch_size=16, val_fraction=0.25, patience=3, noise_std=0.1, warp_max=0.05,
                  n_augment=2, loss="soft_dtw", random_state=11, n_threads=2)
    dec = Cnn1dDecoder(**params)
    assert {k: dec.get_params()[k] for k in params} == params
    assert set(dec.get_params()) == set(params)
    twin = clone(dec)
    assert twin.get_params() == dec.get_params() and twin is not dec
    assert Cnn1dDecoder(**dec.get_params()).get_params() == dec.get_params()
    X, lab, R = _problem(12, 20)
    fitted = Cnn1dDecoder(max_epochs=2).fit(X, R, lab)
    assert not hasattr(clone(fitted), "module_")
    assert clone(CentroidDecoder()).get_params() == {}


def test_three_stage_network_reaches_odd_lengths() -> None:
    X, lab, R = _problem(10, 37)
    dec = Cnn1dDecoder(channels=(8, 8, 4), kernel_size=4, max_epochs=2).fit(X, R, lab)
    assert dec.module_.L0 == 5                        # ceil(37 / 2**3)
    assert dec.predict(X, lab).shape == (10, 37)


# ------------------------------------------------------------------------ the API, every decoder

def _light() -> list:
    return [CentroidDecoder(), RidgeDecoder(), KnnDecoder(), MlpDecoder(max_iter=50, random_state=0)]


def _all_fast() -> list:
    return _light() + [Cnn1dDecoder(max_epochs=2, n_augment=1),
                       Cnn1dDecoder(max_epochs=2, n_augment=1, loss="soft_dtw"), GprDecoder(n_components=2, random_state=0)]


_IDS = ["centroid", "ridge", "knn", "mlp", "cnn1d", "cnn1d_soft_dtw", "gpr"]


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
@pytest.mark.parametrize("dec", _all_fast(), ids=_IDS)
def test_api_labels_optional_1d_targets_unknown_labels(dec) -> None:
    X, lab, R = _problem(24, 12, K=3)
    fitted = clone(dec).fit(X, R, lab)
    assert fitted.n_features_in_ == 3 and fitted.L_ == 12 and fitted.classes_.tolist() == [0, 1, 2]
    assert fitted.predict(X[:4], lab[:4]).shape == (4, 12)
    assert fitted.predict(X[:0], lab[:0]).shape == (0, 12)
    with pytest.raises(ValueError, match=r"label\(s\) \[3\] were never seen in fit \(known labels: \[0, 1, 2\]\)"):
        fitted.predict(X[:2], np.array([0, 3]))
    one = clone(dec).fit(X, R)                                          # labels=None: one cluster
    assert one.classes_.tolist() == [0] and one.predict(X[:3]).shape == (3, 12)
    with pytest.raises(ValueError, match=r"label\(s\) \[1\] were never seen"):
        one.predict(X[:2], np.array([0, 1]))
    flat = clone(dec).fit(X, R[:, 0], lab)                              # 1-D target: L = 1, 1-D output
    assert flat.L_ == 1 and flat.predict(X[:5], lab[:5]).shape == (5,)
    with pytest.raises(NotFittedError):
        clone(dec).predict(X, lab)


def test_the_light_decoders_module_is_torch_free_and_the_cnn_module_holds_only_the_cnn() -> None:
    assert decoders.__all__ == ["Cnn1dDecoder"] and not hasattr(decoders, "CentroidDecoder")
    code = ("import sys, copacc.zoo.decoders, copacc.zoo.classifiers; "
            "bad = [m for m in ('torch', 'sktime') if m in sys.modules]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


# -------------------------------------------------------------------- known answers, light decoders

def test_ridge_decoder_recovers_an_exactly_linear_residual_map() -> None:
    rng = np.random.default_rng(0)
    N, F, L, K = 60, 4, 7, 3
    X = rng.normal(size=(N, F)) * [1.0, 10.0, 0.1, 100.0] + [0.0, 5.0, -1.0, 50.0]    # mixed units
    lab = np.arange(N) % K
    B, offset, c = rng.normal(size=(F, L)), rng.normal(size=(K, L)), rng.normal(size=L)
    R = X @ B + offset[lab] + c                                         # r = x B + d_label + c, exactly
    dec = RidgeDecoder(alpha=1e-10).fit(X, R, lab)
    X_new, lab_new = rng.normal(size=(10, F)) * 3.0, rng.integers(0, K, 10)
    np.testing.assert_allclose(dec.predict(X_new, lab_new), X_new @ B + offset[lab_new] + c, atol=1e-6)
    # a strong penalty shrinks towards the mean residual
    shrunk = RidgeDecoder(alpha=1e6).fit(X, R, lab).predict(X_new, lab_new)
    np.testing.assert_allclose(shrunk, np.tile(R.mean(axis=0), (10, 1)), atol=0.05 * np.abs(R).max())


def test_gpr_decoder_learns_a_nonlinear_map_ridge_cannot_and_uses_the_label() -> None:
    rng = np.random.default_rng(3)
    N, L = 90, 20
    X = rng.uniform(-2.0, 2.0, size=(N + 40, 2))
    lab = rng.integers(0, 2, N + 40)
    t = np.linspace(0.0, 1.0, L)
    R = (np.sin(2.0 * X[:, :1]) + 0.6 * lab[:, None]) * np.sin(np.pi * t) + 0.01 * rng.standard_normal((N + 40, L))
    fit_i, test_i = slice(0, N), slice(N, None)
    gpr = GprDecoder(n_components=3, random_state=0).fit(X[fit_i], R[fit_i], lab[fit_i])
    rmse = {name: float(np.sqrt(((d.predict(X[test_i], lab[test_i]) - R[test_i]) ** 2).mean()))
            for name, d in (("gpr", gpr), ("ridge", RidgeDecoder(alpha=1e-6).fit(X[fit_i], R[fit_i], lab[fit_i])))}
    assert rmse["gpr"] < 0.05 < 0.2 < rmse["ridge"]
    # the label matters: swapping it moves the prediction by the label's offset, 0.6 sin(pi t)
    swap = gpr.predict(X[test_i], 1 - lab[test_i]) - gpr.predict(X[test_i], lab[test_i])
    np.testing.assert_allclose(swap, (0.6 * (1 - 2 * lab[test_i]))[:, None] * np.sin(np.pi * t), atol=0.08)
    # seeded restarts are reproducible
    again = GprDecoder(n_components=3, n_restarts_optimizer=1, random_state=0)
    np.testing.assert_array_equal(clone(again).fit(X[fit_i], R[fit_i], lab[fit_i]).predict(X[test_i], lab[test_i]),
                                  clone(again).fit(X[fit_i], R[fit_i], lab[fit_i]).predict(X[test_i], lab[test_i]))


def test_knn_decoder_one_neighbour_returns_training_residuals_and_never_mixes_labels() -> None:
    rng = np.random.default_rng(1)
    X = rng.normal(size=(30, 3))
    lab = np.arange(30) % 2
    R = rng.normal(size=(30, 8))
    dec = KnnDecoder(n_neighbors=1).fit(X, R, lab)
    np.testing.assert_array_equal(dec.predict(X, lab), R)               # each training input: its residual
    # the same contexts with the other label: the nearest event *of that label*, never the own row
    other = dec.predict(X, 1 - lab)
    for i in range(30):
        same = np.flatnonzero(lab == 1 - lab[i])
        j = same[np.argmin(np.linalg.norm(dec.scaler_.transform(X[same]) - dec.scaler_.transform(X[i:i + 1]),
                                          axis=1))]
        np.testing.assert_array_equal(other[i], R[j])
    # label 1's residuals are far from label 0's: no prediction for label 0 leaves label 0's range
    R2 = np.where(lab[:, None] == 0, 0.0, 100.0) + R
    p = KnnDecoder(n_neighbors=5, weights="uniform").fit(X, R2, lab).predict(rng.normal(size=(50, 3)),
                                                                              np.zeros(50, int))
    assert p.max() < 50.0 and dec.fallback_labels_.size == 0


def test_knn_decoder_small_label_falls_back_to_all_events(caplog) -> None:
    X = np.arange(8.0)[:, None]
    lab = np.array([0, 0, 0, 0, 0, 0, 1, 1])                            # label 1: 2 < n_neighbors events
    R = np.where(lab == 0, 0.0, 1.0)[:, None] * np.ones((1, 3))
    with caplog.at_level("WARNING"):
        dec = KnnDecoder(n_neighbors=3, weights="uniform").fit(X, R, lab)
    assert dec.fallback_labels_.tolist() == [1] and "fewer than n_neighbors" in caplog.text
    # x = 7 with label 1: the 3 nearest of all events are x = 7, 6 (label 1) and 5 (label 0)
    np.testing.assert_allclose(dec.predict([[7.0]], [1]), [[2 / 3] * 3])
    np.testing.assert_allclose(dec.predict([[7.0]], [0]), [[0.0] * 3])   # label 0 stays within label 0
    with pytest.raises(ValueError, match="n_neighbors = 9 is larger than the number of training events"):
        KnnDecoder(n_neighbors=9).fit(X, R, lab)
    with pytest.raises(ValueError, match="weights must be one of"):
        KnnDecoder(weights="gaussian").fit(X, R, lab)


@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_mlp_decoder_is_deterministic_and_learns() -> None:
    X, lab, R = _problem(80, 20, K=2)
    p0 = MlpDecoder(random_state=0).fit(X, R, lab).predict(X, lab)
    p1 = MlpDecoder(random_state=0).fit(X, R, lab).predict(X, lab)
    p2 = MlpDecoder(random_state=1).fit(X, R, lab).predict(X, lab)
    np.testing.assert_array_equal(p0, p1)
    assert not np.allclose(p0, p2)
    assert np.mean((p0 - R) ** 2) < 0.2 * R.var()
    small = MlpDecoder(max_iter=20, random_state=0).fit(X[:10], R[:10], lab[:10])
    assert small.early_stopping_ is False and small.n_iter_ == 20       # too few events to hold out 2
    with pytest.raises(ValueError, match="hidden_layer_sizes must be a non-empty tuple"):
        MlpDecoder(hidden_layer_sizes=()).fit(X, R, lab)


# ------------------------------------------------------------------------------- CNN monitor reports

def test_cnn_reports_one_monitor_value_per_epoch() -> None:
    X, lab, R = _problem(20, 20)
    seen: list[tuple[int, float]] = []
    with monitoring(lambda step, value: seen.append((step, value))):
        dec = Cnn1dDecoder(max_epochs=8, patience=100, n_augment=1, random_state=0).fit(X, R, lab)
    assert [s for s, _ in seen] == list(range(1, dec.n_epochs_ + 1)) == list(range(1, 9))
    assert [v for _, v in seen] == pytest.approx([v for _, v in dec.history_])   # the validation losses
    seen.clear()
    with monitoring(lambda step, value: seen.append((step, value))):   # no validation part: train loss
        dec = Cnn1dDecoder(max_epochs=3, val_fraction=0.0, n_augment=0, random_state=0).fit(X, R, lab)
    assert [v for _, v in seen] == pytest.approx([t for t, _ in dec.history_])


def test_a_pruning_callback_stops_the_fit_and_restores_torch_state() -> None:
    class Pruned(Exception):
        pass

    def prune(step: int, value: float) -> None:
        if step == 2:
            raise Pruned

    X, lab, R = _problem(20, 20)
    threads, det = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    with monitoring(prune), pytest.raises(Pruned):
        Cnn1dDecoder(max_epochs=10, n_augment=1, n_threads=2).fit(X, R, lab)
    assert torch.get_num_threads() == threads and torch.are_deterministic_algorithms_enabled() == det


# ---------------------------------------------------------------------------- configs, sklearn checks

@pytest.mark.parametrize("path", sorted((ROOT / "conf" / "model" / "decoder").glob("*.yaml")), ids=lambda p: p.stem)
def test_decoder_configs_instantiate_with_exactly_the_constructor_args(path) -> None:
    cfg = OmegaConf.create({"seed": 7, "decoder": OmegaConf.load(path)})
    dec = instantiate(cfg.decoder)
    keys = set(OmegaConf.to_container(cfg.decoder)) - {"_target_", "_convert_"}
    assert keys == set(inspect.signature(type(dec)).parameters)
    assert clone(dec).get_params() == dec.get_params()
    if "random_state" in keys:
        assert dec.random_state == 7
    if path.stem == "cnn1d_soft_dtw":
        assert dec.loss == "soft_dtw" and dec.max_epochs * 1.6 < 60     # ~1.5 s / epoch on 107 events


#: checks expected to fail, per decoder class, with the reason (none at present)
EXPECTED_FAILED_CHECKS: dict[str, dict[str, str]] = {}


@pytest.mark.slow   # every check; the fast tier runs the contract checks through the registry (test_estimator_checks)
@pytest.mark.filterwarnings("ignore")
@pytest.mark.parametrize("dec", _all_fast()[:-1], ids=_IDS[:-1])   # GprDecoder (cost: slow): test_estimator_checks
def test_sklearn_estimator_checks(dec) -> None:
    expected = EXPECTED_FAILED_CHECKS.get(type(dec).__name__, {})
    results = check_estimator(dec, on_fail=None, on_skip=None, expected_failed_checks=expected)
    failed = [(r["check_name"], repr(r["exception"])[:300]) for r in results if r["status"] == "failed"]
    assert not failed, failed

# ------------------------------------------------------------------------------------------ learning

def test_overfits_a_tiny_set() -> None:
    X, lab, R = _problem(8, 40)
    dec = Cnn1dDecoder(n_augment=0, noise_std=0.0, warp_max=0.0, val_fraction=0.0, max_epochs=300,
                       batch_size=8, random_state=0).fit(X, R, lab)
    mse = np.mean((dec.predict(X, lab) - R) ** 2)
    assert mse < 0.05 * R.var(), (mse, R.var())
    # no validation part -> no early stopping, the full budget is trained
    assert dec.n_epochs_ == 300 and len(dec.history_) == 300 and len(dec.val_index_) == 0
    assert np.isnan(dec.best_val_loss_) and all(np.isnan(v) for _, v in dec.history_)


def test_generalises_on_a_structured_problem() -> None:
    rng = np.random.default_rng(1)
    N, L = 180, 50
    X = rng.normal(size=(N, 4))
    lab = rng.integers(0, 2, N)
    bump = np.exp(-0.5 * ((np.linspace(0, 1, L) - 0.4) / 0.12) ** 2)
    amp = X[:, 0] + 0.5 * X[:, 1] * (2 * lab - 1)                       # zero-mean amplitude
    R = 0.05 * amp[:, None] * bump + 0.003 * rng.normal(size=(N, L))
    tr, te = np.arange(120), np.arange(120, N)
    dec = Cnn1dDecoder(max_epochs=150, n_augment=1, patience=20, random_state=0).fit(X[tr], R[tr], lab[tr])
    mse = np.mean((dec.predict(X[te], lab[te]) - R[te]) ** 2)
    mse_zero = np.mean(R[te] ** 2)
    assert mse < 0.5 * mse_zero, (mse, mse_zero)


def test_early_stopping_keeps_the_best_validation_state() -> None:
    rng = np.random.default_rng(2)
    X, lab = rng.normal(size=(30, 3)), np.arange(30) % 3
    R = 0.05 * rng.normal(size=(30, 20))                                # pure noise: stops early
    dec = Cnn1dDecoder(max_epochs=300, patience=5, n_augment=1, random_state=0).fit(X, R, lab)
    vals = [v for _, v in dec.history_]
    assert dec.n_epochs_ < 300 and dec.n_epochs_ == dec.best_epoch_ + 5 == len(vals)
    assert dec.best_val_loss_ == min(vals) == vals[dec.best_epoch_ - 1]
    # the kept weights are the best ones: the un-augmented validation loss is reproduced by predict
    v = dec.val_index_
    assert len(v) == 6 and sorted(np.bincount(lab[v])) == [2, 2, 2]     # stratified 20 %
    z = (dec.predict(X[v], lab[v]) - R[v]) / dec.r_scale_
    assert np.mean(z ** 2) == pytest.approx(dec.best_val_loss_, rel=1e-4)


def test_same_seed_same_predictions_other_seed_different() -> None:
    X, lab, R = _problem(20, 20)
    p0 = Cnn1dDecoder(random_state=3, **FAST).fit(X, R, lab).predict(X, lab)
    p1 = Cnn1dDecoder(random_state=3, **FAST).fit(X, R, lab).predict(X, lab)
    p2 = Cnn1dDecoder(random_state=4, **FAST).fit(X, R, lab).predict(X, lab)
    np.testing.assert_array_equal(p0, p1)
    assert not np.allclose(p0, p2)


def test_fit_leaves_global_torch_state_alone() -> None:
    X, lab, R = _problem(10, 20)
    before = torch.are_deterministic_algorithms_enabled()
    rng_state = torch.get_rng_state()
    Cnn1dDecoder(max_epochs=2).fit(X, R, lab)
    assert torch.are_deterministic_algorithms_enabled() == before
    assert torch.equal(torch.get_rng_state(), rng_state)
    torch.use_deterministic_algorithms(True)
    try:
        Cnn1dDecoder(max_epochs=2).fit(X, R, lab)
        assert torch.are_deterministic_algorithms_enabled()
    finally:
        torch.use_deterministic_algorithms(before)


# ------------------------------------------------------------------------------------- augmentation

def test_augment_residuals_is_deterministic_keeps_shape_and_input() -> None:
    R = _problem(6, 30, seed=5)[2]
    R.flags.writeable = False                                           # an in-place write would raise
    R_copy = R.copy()
    a = augment_residuals(R, np.random.default_rng(7), noise_std=0.01, warp_max=0.1, n_copies=3)
    b = augment_residuals(R, np.random.default_rng(7), noise_std=0.01, warp_max=0.1, n_copies=3)
    c = augment_residuals(R, np.random.default_rng(8), noise_std=0.01, warp_max=0.1, n_copies=3)
    assert a.shape == (18, 30)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)
    np.testing.assert_array_equal(R, R_copy)
    assert augment_residuals(R, np.random.default_rng(0), 0.01, 0.1, 0).shape == (0, 30)


def test_augment_residuals_warp_and_noise_bounds() -> None:
    L = 100
    ramp = np.arange(L, dtype=float)[None, :].repeat(50, axis=0)        # r(t) = t shows the warp itself
    w = augment_residuals(ramp, np.random.default_rng(0), noise_std=0.0, warp_max=0.1, n_copies=2)
    disp = np.abs(w - ramp[0])
    assert disp.max() <= 0.1 * L + 1e-9 and disp.max() > 1.0            # bounded, but it does warp
    assert np.all(np.diff(w, axis=1) > 0)                                # monotone time warp
    np.testing.assert_allclose(w[:, [0, -1]], np.tile([0.0, L - 1.0], (100, 1)))  # ends stay
    n = augment_residuals(ramp, np.random.default_rng(0), noise_std=0.2, warp_max=0.0, n_copies=4)
    np.testing.assert_allclose(np.std(n - np.tile(ramp, (4, 1))), 0.2, rtol=0.05)


def test_augmentation_sees_only_the_training_part_and_never_predict(monkeypatch) -> None:
    N, L = 20, 20
    X, lab, R = _problem(N, L, seed=4)
    R[:, 0] = 100.0 + np.arange(N)                                      # row i carries marker 100 + i
    calls: list[tuple[np.ndarray, int]] = []
    original = decoders.augment_residuals

    def spy(R_in, rng, noise_std, warp_max, n_copies):
        calls.append((np.array(R_in, copy=True), n_copies))
        return original(R_in, rng, noise_std, warp_max, n_copies)

    monkeypatch.setattr(decoders, "augment_residuals", spy)
    dec = Cnn1dDecoder(max_epochs=6, patience=100, n_augment=2, val_fraction=0.2, random_state=0)
    dec.fit(X, R, lab)
    n_fit_calls = len(calls)
    assert n_fit_calls == dec.n_epochs_ == 6                            # fresh copies every epoch
    seen: set[int] = set()
    for arr, n_copies in calls:
        assert n_copies == 2
        rows = np.rint(arr[:, 0] - 100.0).astype(int)
        np.testing.assert_array_equal(arr, R[rows])                     # raw training residuals, untouched
        seen.update(rows.tolist())
    assert len(seen) == N - 4                                           # 2 of 10 per label held out
    val = set(dec.val_index_.tolist())
    assert len(val) == 4 and seen.isdisjoint(val) and seen | val == set(range(N))
    dec.predict(X, lab)
    dec.predict(X[val_rows := sorted(val)], lab[val_rows])
    assert len(calls) == n_fit_calls                                    # predict never augments


# ------------------------------------------------------------------------------------- input errors

def test_bad_inputs_raise_clear_errors() -> None:
    X, lab, R = _problem(10, 20)
    dec = Cnn1dDecoder(max_epochs=2)
    Xn = X.copy()
    Xn[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN.*row\(s\) 3"):
        dec.fit(Xn, R, lab)
    with pytest.raises(ValueError, match=r"Expected 2D array, got 1D array"):
        dec.fit(X[:, 0], R, lab)
    with pytest.raises(ValueError, match=r"inconsistent numbers of samples: \[10, 9\]"):
        dec.fit(X, R[:9], lab)
    with pytest.raises(ValueError, match="labels must be a 1-D array of length N = 10"):
        dec.fit(X, R, lab[:8])
    with pytest.raises(ValueError, match="non-negative"):
        dec.fit(X, R, lab - 1)
    with pytest.raises(ValueError, match="needs at least 5 training events; got n_samples = 4"):
        dec.fit(X[:4], R[:4], lab[:4])
    with pytest.raises(ValueError, match="loss must be one of"):
        Cnn1dDecoder(loss="mae").fit(X, R, lab)
    with pytest.raises(NotFittedError):
        Cnn1dDecoder().predict(X, lab)
    with pytest.raises(NotFittedError):
        CentroidDecoder().predict(X, lab)
    dec.fit(X, R, lab)
    with pytest.raises(ValueError, match=r"label\(s\) \[7\] were never seen"):
        dec.predict(X[:3], np.array([0, 7, 1]))
    with pytest.raises(ValueError, match="X has 2 features, but Cnn1dDecoder is expecting 3"):
        dec.predict(X[:, :2], lab)
    with pytest.raises(ValueError, match=r"NaN.*row\(s\) 3"):
        dec.predict(Xn, lab)
    with pytest.raises(ValueError, match="was R passed as labels"):      # the old fit(X, labels, R) order
        dec.fit(X, lab, R)


# ------------------------------------------------------------------------------------------ soft-DTW

def test_soft_dtw_approaches_hard_dtw() -> None:
    x = torch.tensor([[0.0, 1.0, 2.0, 1.0]])
    y = torch.tensor([[0.0, 2.0, 1.0]])
    # by hand: align (0,0) (1,2) (2,2) (1,1) -> 0 + 1 + 0 + 0 = 1
    assert _hard_dtw(x[0].numpy(), y[0].numpy()) == 1.0
    assert float(soft_dtw(x, y, gamma=1e-3)[0]) == pytest.approx(1.0, abs=1e-2)
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(3, 9)), rng.normal(size=(3, 6))
    got = soft_dtw(torch.tensor(a), torch.tensor(b), gamma=1e-3).numpy()
    ref = np.array([_hard_dtw(a[k], b[k]) for k in range(3)])
    assert np.all(got <= ref + 1e-9) and np.all(got >= ref - 1e-3 * 15 * np.log(3))
    # larger gamma: strictly below the hard minimum
    assert float(soft_dtw(x, y, gamma=1.0)[0]) < 1.0


def test_soft_dtw_is_differentiable() -> None:
    rng = np.random.default_rng(1)
    x = torch.tensor(rng.normal(size=(4, 20)), dtype=torch.float32, requires_grad=True)
    y = torch.tensor(rng.normal(size=(4, 20)), dtype=torch.float32)
    loss = soft_dtw_divergence(x, y, gamma=0.1).mean()
    loss.backward()
    assert x.grad is not None and torch.isfinite(x.grad).all() and x.grad.abs().sum() > 0
    xd = torch.tensor(rng.normal(size=(2, 6)), requires_grad=True)
    yd = torch.tensor(rng.normal(size=(2, 5)), requires_grad=True)
    assert torch.autograd.gradcheck(lambda p, q: soft_dtw(p, q, 0.1), (xd, yd))
    div = soft_dtw_divergence(y, y)
    assert torch.allclose(div, torch.zeros(4), atol=1e-4)
    assert (soft_dtw_divergence(x.detach(), y) > 0).all()


def test_soft_dtw_decoder_fits_a_tiny_set() -> None:
    X, lab, R = _problem(8, 20)
    dec = Cnn1dDecoder(loss="soft_dtw", n_augment=0, noise_std=0.0, val_fraction=0.0, max_epochs=80,
                       batch_size=8, random_state=0).fit(X, R, lab)
    train = [t for t, _ in dec.history_]
    assert train[-1] < 0.2 * train[0]
    mse = np.mean((dec.predict(X, lab) - R) ** 2)
    assert mse < 0.3 * R.var(), (mse, R.var())


# ------------------------------------------------------------------------------------------ pickling

@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps], ids=["pickle", "cloudpickle"])
def test_pickle_round_trip_predicts_identically(dumps) -> None:
    X, lab, R = _problem(15, 20)
    dec = Cnn1dDecoder(**FAST).fit(X, R, lab)
    back = pickle.loads(dumps(dec))
    np.testing.assert_array_equal(back.predict(X, lab), dec.predict(X, lab))
    assert back.get_params() == dec.get_params() and back.n_epochs_ == dec.n_epochs_


@pytest.mark.parametrize(("cls_path", "old_module"), [
    ("copacc.zoo.decoders.RidgeDecoder", "copacc.zoo.basic_decoders"),
    ("copacc.zoo.decoders.MlpDecoder", "copacc.zoo.basic_decoders"),
    ("copacc.zoo.cnn_decoder.Cnn1dDecoder", "copacc.zoo.decoders"),
])
def test_a_model_pickled_under_the_old_module_names_loads(cls_path: str, old_module: str) -> None:
    """Models logged before the rename (basic_decoders -> decoders, decoders -> cnn_decoder) name the old
    modules in their pickles; they load as the same classes."""
    import importlib
    import pickle
    module, name = cls_path.rsplit(".", 1)
    cls = getattr(importlib.import_module(module), name)
    blob = pickle.dumps(cls(), protocol=0)                      # text protocol: module names end in a newline
    old = blob.replace(f"c{module}\n{name}\n".encode(), f"c{old_module}\n{name}\n".encode())
    assert old != blob
    assert type(pickle.loads(old)) is cls
