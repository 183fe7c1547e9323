"""Predictive distributions: the ProfileDistribution's scores against their definitions, every model's
``predict_dist`` against its point prediction and its construction, and the bimodal case where the
hybrid's mixture puts mass on both profiles a context leads to and the single Gaussians cannot."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate
from scipy.stats import norm

from copacc.zoo.distribution import ProfileDistribution, crps_gaussian, crps_mixture, gaussian, has_predict_dist

# --- the distribution itself -----------------------------------------------------------------------


def _mixture_cdf(y: float, w: np.ndarray, mu: np.ndarray, s: np.ndarray) -> float:
    return float(np.sum(w * norm.cdf((y - mu) / s)))


def _crps_numerical(a: float, w: np.ndarray, mu: np.ndarray, s: np.ndarray) -> float:
    """∫ (F(y) − 1{y ≥ a})² dy, split at a (the integrand jumps there)."""
    left = integrate.quad(lambda y: _mixture_cdf(y, w, mu, s) ** 2, -np.inf, a, limit=200)[0]
    right = integrate.quad(lambda y: (1.0 - _mixture_cdf(y, w, mu, s)) ** 2, a, np.inf, limit=200)[0]
    return left + right


@pytest.mark.parametrize("a", [-2.5, -0.3, 0.0, 0.7, 3.0])
def test_crps_of_a_two_component_mixture_is_the_integral_of_its_definition(a: float) -> None:
    w, mu, s = np.array([0.3, 0.7]), np.array([-1.0, 1.5]), np.array([0.4, 0.9])
    closed = crps_mixture([a], w, mu[:, None], s[:, None])[0]
    assert closed == pytest.approx(_crps_numerical(a, w, mu, s), abs=1e-8)


@pytest.mark.parametrize("a, mu, sigma", [(0.0, 0.0, 1.0), (1.3, -0.2, 0.5), (-4.0, 1.0, 2.0)])
def test_one_component_crps_is_the_gaussian_closed_form(a: float, mu: float, sigma: float) -> None:
    gr = float(crps_gaussian(a, mu, sigma))
    assert gr == pytest.approx(_crps_numerical(a, np.array([1.0]), np.array([mu]), np.array([sigma])), abs=1e-8)
    assert float(crps_mixture([a], [1.0], [[mu]], [[sigma]])[0]) == pytest.approx(gr, abs=1e-12)
    d = ProfileDistribution([[1.0]], [[[mu]]], [[[sigma]]])
    assert float(d.crps([[a]])[0]) == pytest.approx(gr, abs=1e-12)


def test_crps_of_a_point_mass_is_the_absolute_error() -> None:
    d = gaussian(np.zeros((1, 3)), 0.0)
    np.testing.assert_allclose(d.crps([[1.0, -2.0, 0.5]]), [(1.0 + 2.0 + 0.5) / 3], atol=1e-9)


def test_coverage_of_a_known_gaussian_is_its_level_on_samples() -> None:
    rng = np.random.default_rng(0)
    mu, sd = rng.normal(size=(400, 50)), rng.uniform(0.2, 2.0, size=(400, 50))
    d = gaussian(mu, sd)
    A = mu + sd * rng.standard_normal(mu.shape)
    for level in (0.5, 0.9, 0.95):
        assert d.coverage(A, level).mean() == pytest.approx(level, abs=0.01)
    assert d.coverage(A + 3 * sd, 0.9).mean() < 0.1                     # a shifted truth is not covered
    np.testing.assert_allclose(d.width(0.9), (2 * norm.ppf(0.95) * sd).mean(axis=1))


def test_quantile_of_a_mixture_inverts_its_cdf() -> None:
    rng = np.random.default_rng(1)
    w = rng.dirichlet(np.ones(3), size=4)                                # (4, 3)
    d = ProfileDistribution(w, rng.normal(scale=2.0, size=(4, 3, 5)), rng.uniform(0.1, 1.0, size=(4, 3, 5)))
    qs = np.array([0.01, 0.05, 0.3, 0.5, 0.77, 0.95, 0.999])
    Q = d.quantile(qs)                                                   # (7, 4, 5)
    assert Q.shape == (7, 4, 5) and (np.diff(Q, axis=0) > 0).all()
    np.testing.assert_allclose(d.cdf(Q), np.broadcast_to(qs[:, None, None], Q.shape), atol=1e-9)
    m, j = 2, 3                                                          # one point against scipy
    assert _mixture_cdf(Q[4, m, j], d.weights[m], d.means[m, :, j], d.stds[m, :, j]) == pytest.approx(0.77, abs=1e-9)
    lo, hi = d.interval(0.9)
    np.testing.assert_allclose(lo, Q[1]) and np.testing.assert_allclose(hi, Q[5])
    # a weightless component and two modes with a gap between them (a flat CDF at 0.5)
    e = ProfileDistribution([[1.0, 0.0], [0.5, 0.5]], [[[0.0], [40.0]], [[-3.0], [3.0]]], [[[1.0], [1.0]], [[0.2], [0.2]]])
    Qe = e.quantile(qs)                                                  # (7, 2, 1)
    np.testing.assert_allclose(Qe[:, 0, 0], norm.ppf(qs), atol=1e-9)    # the weightless one changes nothing
    np.testing.assert_allclose(e.cdf(Qe), np.broadcast_to(qs[:, None, None], Qe.shape), atol=1e-9)
    assert -2.0 < e.quantile(0.5)[1, 0] < 2.0                            # somewhere in the gap


def test_samples_draw_one_component_per_profile_and_match_the_moments() -> None:
    d = ProfileDistribution([[0.25, 0.75]], [[[-5.0] * 4, [5.0] * 4]], 0.5)
    Y = d.sample(4000, random_state=0)                                   # (4000, 1, 4)
    side = np.sign(Y[:, 0])
    assert (side == side[:, :1]).all()                                   # every point of a profile on one side
    assert (side[:, 0] > 0).mean() == pytest.approx(0.75, abs=0.02)
    np.testing.assert_allclose(Y[:, 0].mean(axis=0), d.mean()[0], atol=0.2)
    np.testing.assert_allclose(Y[:, 0].std(axis=0), d.std()[0], rtol=0.03)
    np.testing.assert_array_equal(Y, d.sample(4000, random_state=0))    # same seed, same draws


def test_energy_score_of_one_point_is_the_crps() -> None:
    d = ProfileDistribution([[0.4, 0.6]] * 3, [[[0.0], [2.0]]] * 3, [[[0.5], [1.0]]] * 3)
    A = np.array([[0.3], [1.5], [-1.0]])
    np.testing.assert_allclose(d.energy_score(A, n_samples=3000, random_state=0), d.crps(A), rtol=0.05)


def test_logpdf_is_the_product_of_the_points_densities_for_one_component() -> None:
    d = gaussian(np.array([[0.0, 1.0]]), np.array([1.0, 2.0]))
    assert float(d.logpdf([[0.5, 0.0]])[0]) == pytest.approx(norm.logpdf(0.5) + norm.logpdf(0.0, 1.0, 2.0))


@pytest.mark.parametrize("kw, match", [
    ({"weights": [[1.0]], "means": [[0.0, 1.0]], "stds": 1.0}, "means must be"),
    ({"weights": [[0.5, 0.5]], "means": [[[0.0]]], "stds": 1.0}, "weights must be"),
    ({"weights": [[0.6, 0.6]], "means": [[[0.0], [1.0]]], "stds": 1.0}, "sum to 1"),
    ({"weights": [[1.0]], "means": [[[0.0]]], "stds": -1.0}, ">= 0"),
    ({"weights": [[1.0]], "means": [[[0.0, 1.0]]], "stds": [1.0, 2.0, 3.0]}, "broadcastable"),
    ({"weights": [[1.0]], "means": [[[np.nan]]], "stds": 1.0}, "finite"),
])
def test_bad_shapes_and_values_are_refused_clearly(kw: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ProfileDistribution(**kw)


def test_observations_and_levels_are_checked() -> None:
    d = gaussian(np.zeros((2, 3)), 1.0)
    with pytest.raises(ValueError, match=r"\(M, L\) = \(2, 3\)"):
        d.crps(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="level"):
        d.interval(1.0)


# --- the models' distributions --------------------------------------------------------------------

def _data(n: int = 60, L: int = 20, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 3))
    tau = np.linspace(0, 1, L)
    A = np.outer(X[:, 0], np.sin(np.pi * tau)) + np.outer(X[:, 1] > 0, tau) + 0.1 * rng.normal(size=(n, L))
    return X, A


def test_gpr_distribution_mean_is_predict_and_its_variance_maps_through_scaler_and_pca() -> None:
    from copacc.zoo.probabilistic import GprProfile
    X, A = _data()
    gpr = GprProfile(n_components=2, random_state=0).fit(X, A)
    d = gpr.predict_dist(X[:5])
    assert d.C == 1
    np.testing.assert_allclose(d.mean(), gpr.predict(X[:5]), rtol=0, atol=1e-12)
    # the linear map from standardised scores to the profile, by differences, and the GPs' own stds
    Xs = gpr.scaler_.transform(X[:5])
    s = np.column_stack([g.predict(Xs, return_std=True)[1] for g in gpr.gprs_])          # (5, 2)
    base = gpr.pca_.inverse_transform(gpr.score_scaler_.inverse_transform(np.zeros((1, 2))))
    J = np.vstack([gpr.pca_.inverse_transform(gpr.score_scaler_.inverse_transform(np.eye(2)[[j]])) - base
                   for j in range(2)])                                                    # (2, L)
    var = (s ** 2) @ (J ** 2) + gpr.trunc_var_
    np.testing.assert_allclose(d.stds[:, 0] ** 2, var, rtol=1e-10)
    resid = A - gpr.pca_.inverse_transform(gpr.pca_.transform(A))
    np.testing.assert_allclose(gpr.trunc_var_, (resid ** 2).mean(axis=0))
    assert (gpr.trunc_var_ > 0).all()


def test_gmr_distribution_is_the_conditional_mixture() -> None:
    from copacc.zoo.probabilistic import GmrProfile, _full_covariances
    X, A = _data()
    gmr = GmrProfile(n_components=3, n_pca=3, random_state=0).fit(X, A)
    d = gmr.predict_dist(X[:6])
    assert d.C == 3
    np.testing.assert_allclose(d.weights, gmr.predict_weights(X[:6]))
    np.testing.assert_allclose(d.mean(), gmr.predict(X[:6]), rtol=0, atol=1e-12)
    # component 0's conditional covariance, by the Schur complement, through the same linear map
    F = X.shape[1]
    S = _full_covariances(gmr.gmm_)[0]
    cond = S[F:, F:] - S[F:, :F] @ np.linalg.solve(S[:F, :F], S[:F, F:])
    W = gmr.pca_.components_ * gmr.score_scaler_.scale_[:, None]
    np.testing.assert_allclose(d.stds[0, 0] ** 2, np.diag(W.T @ cond @ W) + gmr.trunc_var_, rtol=1e-9)


def _hybrid(classifier=None, decoder=None, **kw):
    from sklearn.ensemble import RandomForestClassifier

    from copacc.zoo.clustering import AgglomerativeClusterer
    from copacc.zoo.decoders import RidgeDecoder
    from copacc.zoo.k_selection import FixedK
    from copacc.zoo.pipeline import HybridProfilePredictor
    return HybridProfilePredictor(AgglomerativeClusterer(), FixedK(2),
                                  classifier or RandomForestClassifier(n_estimators=30, random_state=0),
                                  decoder or RidgeDecoder(), **kw)


def test_hybrid_mixture_mean_is_its_soft_prediction_and_hard_predict_is_unchanged() -> None:
    X, A = _data()
    hard = _hybrid().fit(X, A)
    soft = _hybrid(prediction="soft").fit(X, A)
    d = hard.predict_dist(X[:8])
    np.testing.assert_allclose(d.mean(), soft.predict(X[:8]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(d.weights, hard.predict_cluster_proba(X[:8]))
    lab = hard.predict_labels(X[:8])
    comp = d.means[np.arange(8), np.searchsorted(hard.classifier_.classes_, lab)]
    np.testing.assert_array_equal(comp, hard.predict(X[:8]))            # the hard profile is its label's component
    one = hard.predict_dist(X[:8], labels=lab)                           # given labels: one component each
    assert one.C == 1 and np.array_equal(one.means[:, 0], hard.predict(X[:8]))


def test_hybrid_residual_spread_is_the_within_cluster_spread_around_the_centroid() -> None:
    X, A = _data()
    h = _hybrid().fit(X, A)
    for k in range(h.k_):
        R = A[h.labels_ == k] - h.centroids_[k]
        n = len(R)
        np.testing.assert_allclose(h.resid_std_[k], np.sqrt((1 + 1 / n) * (R ** 2).sum(axis=0) / (n - 1)))


def test_mlp_spread_is_the_rms_of_its_validation_residuals() -> None:
    from copacc.zoo.mlp_profile import MlpProfile
    X, A = _data()
    mlp = MlpProfile(hidden=(8,), max_epochs=20, random_state=0).fit(X, A)
    v = mlp.val_index_
    assert mlp.resid_source_ == "validation" and len(v) == 12
    np.testing.assert_allclose(mlp.resid_std_, np.sqrt(((A[v] - mlp.predict(X[v])) ** 2).mean(axis=0)), rtol=1e-12)
    d = mlp.predict_dist(X[:3])
    np.testing.assert_array_equal(d.mean(), mlp.predict(X[:3]))


@pytest.mark.parametrize("name", ["mean", "ridge", "knn", "knn_uniform"])
def test_point_models_spread_is_their_exact_leave_one_out_rms(name: str) -> None:
    from sklearn.base import clone

    from copacc.zoo.end_to_end import KnnProfile, MeanProfile, RidgeProfile
    X, A = _data(n=30)
    model = {"mean": MeanProfile(), "ridge": RidgeProfile(alpha=2.0), "knn": KnnProfile(n_neighbors=4),
             "knn_uniform": KnnProfile(n_neighbors=4, weights="uniform")}[name]
    fitted = clone(model).fit(X, A)
    loo = []
    for i in range(len(X)):                                              # refit without event i, the scaler held
        keep = np.arange(len(X)) != i
        m = clone(model).fit(X[keep], A[keep])
        if name != "mean":                                               # the closed forms hold the scaler fixed
            m.scaler_ = fitted.scaler_
            inner = m.ridge_ if name == "ridge" else m.knn_
            inner.fit(fitted.scaler_.transform(X[keep]), A[keep])
        loo.append(A[i] - m.predict(X[i:i + 1])[0])
    np.testing.assert_allclose(fitted.loo_std_, np.sqrt(np.mean(np.square(loo), axis=0)), rtol=1e-9)
    d = fitted.predict_dist(X[:4])
    np.testing.assert_array_equal(d.mean(), fitted.predict(X[:4]))


def test_a_point_model_without_leave_one_out_residuals_has_no_distribution() -> None:
    from copacc.zoo.end_to_end import MeanProfile
    m = MeanProfile().fit(np.zeros((1, 2)), np.ones((1, 3)))
    with pytest.raises(ValueError, match="leave-one-out"):
        m.predict_dist(np.zeros((1, 2)))


def test_every_registered_predictor_declares_and_has_predict_dist() -> None:
    from copacc.zoo.base import BaseProfilePredictor
    from copacc.zoo.registry import components
    preds = components("predictor")
    assert preds and {c.name for c in components("predictor", predict_dist=True)} == {c.name for c in preds}
    for c in preds:
        assert has_predict_dist(c.cls) and callable(c.cls.predict_dist), c.id

    class PointOnly(BaseProfilePredictor):
        def _fit(self, X, A):
            return self
    assert not has_predict_dist(PointOnly()) and not has_predict_dist(object())


def test_predict_dist_validates_its_input_like_predict() -> None:
    from copacc.zoo.end_to_end import RidgeProfile
    X, A = _data(n=20)
    m = RidgeProfile().fit(X, A)
    with pytest.raises(ValueError, match="expecting 3 features"):
        m.predict_dist(np.zeros((2, 4)))


# --- the bimodal case ------------------------------------------------------------------------------

def _bimodal(n: int = 120, L: int = 40, seed: int = 0):
    """Contexts that say nothing about the sign: each profile is +bump or −bump with probability 1/2."""
    rng = np.random.default_rng(seed)
    bump = np.sin(np.pi * np.linspace(0, 1, L))
    X = rng.normal(size=(n, 3))
    A = rng.choice([-1.0, 1.0], n)[:, None] * bump + 0.1 * rng.normal(size=(n, L))
    return X, A, bump, rng.normal(size=(10, 3))


def _n_peaks(d: ProfileDistribution, m: int, point: int) -> int:
    """Local maxima of the marginal density of one point on a fine grid."""
    y = np.linspace(-2.5, 2.5, 1001)
    s = d.stds[m, :, point, None]
    pdf = (d.weights[m, :, None] * norm.pdf((y - d.means[m, :, point, None]) / s) / s).sum(axis=0)
    return int(((pdf[1:-1] > pdf[:-2]) & (pdf[1:-1] > pdf[2:])).sum())


@pytest.fixture(scope="module")
def bimodal_models():
    from copacc.zoo.classifiers import ScaledLogisticRegression
    from copacc.zoo.decoders import CentroidDecoder
    from copacc.zoo.mlp_profile import MlpProfile
    from copacc.zoo.probabilistic import GmrProfile, GprProfile
    X, A, bump, Xt = _bimodal()
    models = {"hybrid": _hybrid(ScaledLogisticRegression(), CentroidDecoder()),
              "gpr": GprProfile(n_components=2, random_state=0),
              "gmr_1": GmrProfile(n_components=1, random_state=0),
              "mlp": MlpProfile(hidden=(16,), max_epochs=60, random_state=0)}
    return {k: m.fit(X, A).predict_dist(Xt) for k, m in models.items()}, bump


def test_the_hybrid_mixture_puts_mass_on_both_profiles_of_a_context(bimodal_models) -> None:
    dists, bump = bimodal_models
    d = dists["hybrid"]
    assert d.C == 2 and (d.weights >= 0.3).all()                         # measured 0.48-0.52
    signs = sorted(np.sign(d.means[0, :, 20]))
    assert signs == [-1.0, 1.0]
    for s in (-1, 1):                                                    # one component at each shape
        near = np.sqrt(((d.means - s * bump) ** 2).mean(axis=2)).min(axis=1)
        assert (near < 0.1).all()
    assert all(_n_peaks(d, m, 20) == 2 for m in range(d.M))
    # both shapes are likely under the mixture, far more than under GPR's single Gaussian
    for s in (-1, 1):
        true = np.tile(s * bump, (d.M, 1))
        assert (d.logpdf(true) > dists["gpr"].logpdf(true) + 20).all()   # measured ~54 against ~-30


@pytest.mark.parametrize("name", ["gpr", "gmr_1", "mlp"])
def test_single_gaussian_models_put_one_peak_between_the_two_profiles(bimodal_models, name: str) -> None:
    dists, bump = bimodal_models
    d = dists[name]
    assert d.C == 1 and all(_n_peaks(d, m, 20) == 1 for m in range(d.M))
    centre = d.mean()[:, 20]                                             # between −1 and +1, near 0
    assert (np.abs(centre) < 0.5).all()
    assert (d.stds[:, 0, 20] > 0.7).all()                                # wide instead of bimodal
