"""Probabilistic end-to-end baselines: Gaussian process and Gaussian mixture regression on PCA scores.

Two of the end-to-end regressors the paper (Section II) contrasts CoP-ACC with — Gaussian process
regression (Wang 2022) and Gaussian mixture regression (Lefèvre 2016) — as ProfilePredictors
(:class:`~copacc.zoo.base.BaseProfilePredictor`): ``fit(X (N, F), A (N, L))``, ``predict(X (M, F)) ->
(M, L)`` in m/s². Both standardise the context, represent a profile by the standardised scores of a
PCA of the training profiles (``_fit_pca``) and map the predicted scores back by the inverse PCA.
The point regressors (mean, ridge, kNN) are in :mod:`copacc.zoo.end_to_end`; this module does not
import torch.

Both return a predictive distribution (``predict_dist(X) ->``
:class:`~copacc.zoo.distribution.ProfileDistribution`) from their posteriors: the predictive
variance of the standardised scores, mapped through the score scaler and the PCA to a variance per
profile point (``var_l = Σ_ij W_il S_ij W_jl`` with ``W = diag(scale) components``, S the scores'
covariance), plus the variance the PCA truncation leaves (``trunc_var_``: the per-point mean square
of the training profiles' reconstruction residual, which no component models). Each component of
the result is independent across points given the component (see :mod:`copacc.zoo.distribution`).

:class:`GprProfile`
    Gaussian process regression (ARD RBF kernel), one GP per PCA component.
:class:`GmrProfile`
    Gaussian mixture regression: a GMM on the joint (context, PCA scores), predicted as E[a | x].

Examples
--------
>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> X = rng.normal(size=(30, 3))
>>> A = X[:, :1] * np.sin(np.linspace(0, np.pi, 20))          # (30, 20) profiles
>>> [m.fit(X, A).predict(X[:2]).shape for m in (GprProfile(n_components=2, random_state=0),
...                                             GmrProfile(n_components=2, n_pca=2, random_state=0))]
[(2, 20), (2, 20)]
"""

from __future__ import annotations

import logging
import math
import warnings
from typing import Any, ClassVar

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import logsumexp
from sklearn.decomposition import PCA
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from sklearn.mixture import GaussianMixture
from sklearn.preprocessing import StandardScaler
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted

from copacc.zoo._params import check_choice, check_int_param, check_random_state_param, check_real_param
from copacc.zoo.base import BaseProfilePredictor, check_inputs
from copacc.zoo.distribution import PredictiveDistributionMixin, ProfileDistribution, gaussian

__all__ = ["GprProfile", "GmrProfile"]

_log = logging.getLogger(__name__)


def _fit_pca(A: np.ndarray, n_components: int) -> tuple[PCA, np.ndarray, StandardScaler, np.ndarray]:
    """PCA of the profiles (deterministic full SVD) and its standardised scores.

    Returns the PCA, the raw scores (N, P), the scaler of the scores and the standardised scores (N, P).
    """
    pca = PCA(n_components=n_components, svd_solver="full").fit(A)
    scores = pca.transform(A)                                    # (N, P)
    scaler = StandardScaler().fit(scores)
    return pca, scores, scaler, scaler.transform(scores)


def _truncation_variance(pca: PCA, A: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """Per-point mean square of the training profiles' PCA reconstruction residual (L,), (m/s²)²."""
    R = A - pca.inverse_transform(scores)                        # (N, L), column means 0
    return np.mean(R ** 2, axis=0)


def _score_map(pca: PCA, score_scaler: StandardScaler) -> np.ndarray:
    """W (P, L): profile = pca.mean_ + z_std @ W + score mean term, so a score covariance S maps to
    the per-point variance ``einsum("il,ij,jl->l", W, S, W)``."""
    return pca.components_ * score_scaler.scale_[:, None]


# --------------------------------------------------------------------------------------------------
# Gaussian process regression on a PCA basis
# --------------------------------------------------------------------------------------------------

class GprProfile(PredictiveDistributionMixin, BaseProfilePredictor):
    """Gaussian process regression of the profile's PCA scores on the standardised context.

    The profiles are projected on their first ``n_components`` principal components
    (``A ≈ mean + scores @ components``); each standardised score gets its own Gaussian process on
    the standardised context with the kernel ``C × RBF(ARD) + White`` — a signal variance, one
    length scale per context feature (automatic relevance determination) and a noise level, all
    fitted by maximising the log marginal likelihood. The prediction is the inverse PCA of the
    posterior means.

    **Predictive distribution** (``predict_dist``, one Gaussian per event): each GP's predictive
    standard deviation (``return_std=True``: the posterior of the latent function *plus* the fitted
    white noise, i.e. the spread of a new profile's score, not only of its mean), the P GPs taken as
    independent, mapped to the per-point variance ``var_l = Σ_j (components_jl · scale_j)² s_j²``,
    plus the PCA truncation variance ``trunc_var_``. Its mean is ``predict``.

    **Why PCA.** A scikit-learn GPR on 100 outputs shares one kernel among them anyway, so it cannot
    learn anything per profile point; the profiles are smooth, so a few components hold nearly all
    their variance, and dropping the rest removes noise (and makes the L-output problem a
    P-output one).

    **Why one GP per component** rather than one multi-output GP on all scores: the components are
    uncorrelated by construction but depend on the context differently (the first may follow the
    speed difference, the third the gap), and their signal-to-noise ratio falls with their rank. A
    shared kernel would force one set of length scales and one noise ratio on all of them; P
    separate GPs (P ≤ 8 by default, N ≈ 100 events: a fraction of a second each) let the ARD length
    scales and the noise level be fitted per component. On structured synthetic data (N = 107,
    F = 11, L = 100) one shared multi-output GP gave a held-out RMSE of 0.28 m/s², the per-component
    GPs 0.11 m/s², at ~0.6 s against ~6 s.

    Parameters
    ----------
    n_components : int, default=8
        PCA components (>= 1); clipped to ``min(N, L)``.
    n_restarts_optimizer : int, default=0
        Extra restarts of the kernel-hyperparameter optimiser from random starts (>= 0).
    random_state : int or None, default=None
        Seed of those restarts.

    Attributes
    ----------
    n_components_ : int
        Components actually used.
    scaler_ : StandardScaler
        Context standardisation.
    pca_ : PCA
        PCA of the training profiles.
    score_scaler_ : StandardScaler
        Standardisation of the PCA scores.
    gprs_ : list of GaussianProcessRegressor
        One fitted GP per component; ``gprs_[j].kernel_`` holds its fitted hyperparameters.
    trunc_var_ : ndarray of shape (L,)
        Per-point variance the PCA truncation leaves in the training profiles, (m/s²)².

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-2, 2, size=(40, 2))
    >>> A = np.sin(X[:, :1]) * np.sin(np.linspace(0, np.pi, 30))        # (40, 30)
    >>> gpr = GprProfile(n_components=2, random_state=0).fit(X, A)
    >>> float(np.abs(gpr.predict(X) - A).max()) < 0.05
    True
    >>> d = gpr.predict_dist(X[:3])
    >>> d.C, bool(np.allclose(d.mean(), gpr.predict(X[:3]))), bool((d.stds > 0).all())
    (1, True, True)
    """

    _tags: ClassVar[dict[str, Any]] = {"cost": "slow", "onnx": True}

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"n_components": 3, "random_state": 0}

    def __init__(self, n_components: int = 8, n_restarts_optimizer: int = 0,
                 random_state: int | None = None) -> None:
        self.n_components = n_components
        self.n_restarts_optimizer = n_restarts_optimizer
        self.random_state = random_state

    def _kernel(self, n_features: int):
        """C × RBF(ARD) + White, initialised for standardised inputs and targets."""
        return (ConstantKernel(1.0, (1e-3, 1e2))
                * RBF(length_scale=np.full(n_features, math.sqrt(n_features)), length_scale_bounds=(1e-2, 1e3))
                + WhiteKernel(noise_level=0.1, noise_level_bounds=(1e-6, 1e1)))

    def _fit(self, X: np.ndarray, A: np.ndarray) -> GprProfile:
        P = check_int_param("n_components", self.n_components, 1)
        restarts = check_int_param("n_restarts_optimizer", self.n_restarts_optimizer, 0)
        check_random_state_param(self.random_state)
        rng = check_random_state(self.random_state)
        N, L = A.shape
        self.n_components_ = min(P, N, L)
        self.scaler_ = StandardScaler().fit(X)
        Xs = self.scaler_.transform(X)                           # (N, F)
        self.pca_, scores, self.score_scaler_, Z = _fit_pca(A, self.n_components_)   # Z (N, P)
        self.trunc_var_ = _truncation_variance(self.pca_, A, scores)   # (L,)
        self.gprs_ = []
        for j in range(self.n_components_):
            gpr = GaussianProcessRegressor(kernel=self._kernel(X.shape[1]), normalize_y=False,
                                           n_restarts_optimizer=restarts, random_state=rng)
            with warnings.catch_warnings(record=True) as caught:
                # ARD drives the length scale of an irrelevant feature to its upper bound: expected
                warnings.simplefilter("always", ConvergenceWarning)
                gpr.fit(Xs, Z[:, j])
            for w in caught:
                _log.debug("GprProfile component %d: %s", j, w.message)
            self.gprs_.append(gpr)
        return self

    def _predict(self, X: np.ndarray) -> np.ndarray:
        Xs = self.scaler_.transform(X)                           # (M, F)
        Z = np.column_stack([g.predict(Xs) for g in self.gprs_])  # (M, P) standardised scores
        return self.pca_.inverse_transform(self.score_scaler_.inverse_transform(Z))  # (M, L)

    def _predict_dist(self, X: np.ndarray) -> ProfileDistribution:
        check_is_fitted(self, "trunc_var_")
        Xs = self.scaler_.transform(X)                           # (M, F)
        out = [g.predict(Xs, return_std=True) for g in self.gprs_]
        Z = np.column_stack([m for m, _ in out])                 # (M, P) standardised scores
        S = np.column_stack([s for _, s in out])                 # (M, P) their predictive stds
        mean = self.pca_.inverse_transform(self.score_scaler_.inverse_transform(Z))   # (M, L)
        W = _score_map(self.pca_, self.score_scaler_)            # (P, L)
        var = (S ** 2) @ (W ** 2) + self.trunc_var_              # (M, L), independent GPs
        return gaussian(mean, np.sqrt(var))


# --------------------------------------------------------------------------------------------------
# Gaussian mixture regression
# --------------------------------------------------------------------------------------------------

_COVARIANCE_TYPES = ("full", "tied", "diag", "spherical")


def _full_covariances(gmm: GaussianMixture) -> np.ndarray:
    """The mixture's covariances as (K, D, D) whatever its covariance_type."""
    K, D = gmm.means_.shape
    c = gmm.covariances_
    if gmm.covariance_type == "full":
        return np.asarray(c)
    if gmm.covariance_type == "tied":
        return np.broadcast_to(c, (K, D, D)).copy()
    if gmm.covariance_type == "diag":
        return np.stack([np.diag(ck) for ck in c])
    return np.stack([ck * np.eye(D) for ck in c])               # spherical


class GmrProfile(PredictiveDistributionMixin, BaseProfilePredictor):
    """Gaussian mixture regression (Lefèvre et al. 2016): a GMM on the joint (context, profile) space,
    predicted as the conditional expectation of the profile given the context.

    The profiles are reduced to ``n_pca`` PCA scores; a Gaussian mixture with ``n_components``
    components is fitted (EM, :class:`~sklearn.mixture.GaussianMixture`) on the joint vectors
    ``[x_std, z_std]`` (standardised context, standardised scores). For a new context, with
    ``μ_k = [μ_x,k, μ_a,k]`` and ``Σ_k = [[Σ_xx,k, Σ_xa,k], [Σ_ax,k, Σ_aa,k]]``,

    ``E[z | x] = Σ_k w_k(x) (μ_a,k + Σ_ax,k Σ_xx,k⁻¹ (x − μ_x,k))``,
    ``w_k(x) = π_k N(x; μ_x,k, Σ_xx,k) / Σ_j π_j N(x; μ_x,j, Σ_xx,j)``,

    with the weights computed in log space (Cholesky factors of Σ_xx,k, then ``logsumexp``), so a
    context far from every component does not underflow to 0/0. The prediction is the inverse
    PCA of ``E[z | x]``. Each component is a local linear regime; their soft switching lets the
    model produce distinct peaks a single linear map cannot. With ``covariance_type="diag"`` or
    ``"spherical"`` the cross-covariance is zero and the prediction is a context-weighted mix of
    the components' mean profiles.

    **Predictive distribution** (``predict_dist``): the conditional mixture itself — weights
    ``w_k(x)``, component means the inverse PCA of ``μ_a,k + Σ_ax,k Σ_xx,k⁻¹ (x − μ_x,k)``, and the
    conditional covariances ``Σ_aa,k − Σ_ax,k Σ_xx,k⁻¹ Σ_xa,k`` mapped through the score scaler and the
    PCA to per-point variances, plus the PCA truncation variance ``trunc_var_``: C = ``n_components_``
    components. Its mean is ``predict``.

    Parameters
    ----------
    n_components : int, default=3
        Mixture components (>= 1); clipped to the number of training events N (EM needs at least
        one event per component).
    n_pca : int, default=5
        PCA scores that represent a profile (>= 1); clipped to ``min(N, L)``.
    covariance_type : {"full", "tied", "diag", "spherical"}, default="full"
        Covariance structure of the components (as in GaussianMixture).
    reg_covar : float, default=1e-6
        Added to the covariance diagonals (standardised units, > 0); keeps them positive definite.
        Raise it if the fit reports ill-defined covariances.
    random_state : int or None, default=None
        Seed of the k-means initialisation of EM.

    Attributes
    ----------
    n_components_, n_pca_ : int
        Sizes actually used.
    scaler_ : StandardScaler
        Context standardisation.
    pca_ : PCA
        PCA of the training profiles.
    score_scaler_ : StandardScaler
        Standardisation of the PCA scores.
    gmm_ : GaussianMixture
        The joint mixture over ``F + n_pca_`` dimensions (context first).
    trunc_var_ : ndarray of shape (L,)
        Per-point variance the PCA truncation leaves in the training profiles, (m/s²)².

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> x = rng.uniform(-3, 3, size=(200, 1))
    >>> shape = np.sin(np.linspace(0, np.pi, 20))
    >>> A = np.where(x > 0, 2.0 - x, x) * shape                   # two linear regimes
    >>> gmr = GmrProfile(n_components=2, n_pca=1, random_state=0).fit(x, A)
    >>> np.round(gmr.predict([[-2.0], [2.0]])[:, 10], 1)          # mid-profile, truth -2.0 and 0.0
    array([-2.,  0.])
    >>> d = gmr.predict_dist([[-2.0], [2.0]])
    >>> d.C, np.round(d.weights.max(axis=1), 2).tolist(), bool(np.allclose(d.mean(), gmr.predict([[-2.0], [2.0]])))
    (2, [1.0, 1.0], True)
    """

    _tags: ClassVar[dict[str, Any]] = {"onnx": True}      # copacc.export.onnx_export knows it

    @classmethod
    def get_test_params(cls) -> dict[str, Any]:
        """Small arguments for the estimator checks and smoke tests."""
        return {"n_components": 2, "random_state": 0}

    def __init__(self, n_components: int = 3, n_pca: int = 5, covariance_type: str = "full",
                 reg_covar: float = 1e-6, random_state: int | None = None) -> None:
        self.n_components = n_components
        self.n_pca = n_pca
        self.covariance_type = covariance_type
        self.reg_covar = reg_covar
        self.random_state = random_state

    def _fit(self, X: np.ndarray, A: np.ndarray) -> GmrProfile:
        K = check_int_param("n_components", self.n_components, 1)
        P = check_int_param("n_pca", self.n_pca, 1)
        cov_type = check_choice("covariance_type", self.covariance_type, _COVARIANCE_TYPES)
        reg = check_real_param("reg_covar", self.reg_covar, 0.0, low_open=True)
        check_random_state_param(self.random_state)
        N, L = A.shape
        F = X.shape[1]
        self.n_components_ = min(K, N)
        if self.n_components_ < K:
            _log.info("GmrProfile: n_components = %d clipped to N = %d training events", K, N)
        self.n_pca_ = min(P, N, L)
        self.scaler_ = StandardScaler().fit(X)
        self.pca_, scores, self.score_scaler_, Z = _fit_pca(A, self.n_pca_)      # Z (N, P)
        self.trunc_var_ = _truncation_variance(self.pca_, A, scores)            # (L,)
        J = np.hstack([self.scaler_.transform(X), Z])            # (N, F + P) joint, standardised
        gmm = GaussianMixture(n_components=self.n_components_, covariance_type=cov_type, reg_covar=reg,
                              random_state=self.random_state)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", ConvergenceWarning)
                gmm.fit(J)
        except ValueError as e:
            raise ValueError(
                f"GmrProfile: the Gaussian mixture could not be fitted on N = {N} events in "
                f"{F + self.n_pca_} joint dimensions with n_components = {self.n_components_}, "
                f"covariance_type = {cov_type!r}, reg_covar = {reg:g}: {e} — use fewer components, "
                f"a larger reg_covar, or covariance_type='diag'") from e
        for w in caught:
            _log.warning("GmrProfile: %s", w.message)
        self.gmm_ = gmm

        # conditioning on x, precomputed per component
        S = _full_covariances(gmm)                               # (K, D, D)
        self.mu_x_ = gmm.means_[:, :F]                           # (K, F)
        self.mu_a_ = gmm.means_[:, F:]                           # (K, P)
        self.chol_xx_ = np.linalg.cholesky(S[:, :F, :F])         # (K, F, F) lower
        # B_k = Σ_ax Σ_xx⁻¹  (K, P, F), from Σ_xx B_kᵀ = Σ_xa
        self.coef_ = np.stack([np.linalg.solve(S[k, :F, :F], S[k, :F, F:]).T for k in range(len(S))])
        logdet = 2.0 * np.log(np.diagonal(self.chol_xx_, axis1=1, axis2=2)).sum(axis=1)     # (K,)
        self.log_norm_ = np.log(gmm.weights_) - 0.5 * (F * math.log(2 * math.pi) + logdet)  # (K,)
        return self

    def predict_weights(self, X: Any) -> np.ndarray:
        """The components' responsibilities ``w_k(x)`` for contexts ``X`` (M, F) -> (M, K), rows sum to 1.

        Which local regime the model believes each context is in (the end-to-end analogue of the
        hybrid's cluster probabilities).
        """
        check_is_fitted(self, "gmm_")
        X, _ = check_inputs(X, n_features=self.n_features_in_)
        return np.exp(self._log_weights(self.scaler_.transform(X)))

    def _log_weights(self, Xs: np.ndarray) -> np.ndarray:
        """log w_k(x) (M, K) for standardised contexts (M, F)."""
        logp = np.empty((len(Xs), len(self.mu_x_)))               # (M, K)
        for k, (mu, Lk) in enumerate(zip(self.mu_x_, self.chol_xx_)):
            u = solve_triangular(Lk, (Xs - mu).T, lower=True)     # (F, M), uᵀu = Mahalanobis²
            logp[:, k] = self.log_norm_[k] - 0.5 * np.sum(u * u, axis=0)
        return logp - logsumexp(logp, axis=1, keepdims=True)

    def _predict(self, X: np.ndarray) -> np.ndarray:
        Xs = self.scaler_.transform(X)                           # (M, F)
        w = np.exp(self._log_weights(Xs))                        # (M, K)
        Z = np.zeros((len(Xs), self.mu_a_.shape[1]))             # (M, P)
        for k in range(len(self.mu_a_)):
            cond = self.mu_a_[k] + (Xs - self.mu_x_[k]) @ self.coef_[k].T       # (M, P)
            Z += w[:, k:k + 1] * cond
        return self.pca_.inverse_transform(self.score_scaler_.inverse_transform(Z))   # (M, L)

    def _predict_dist(self, X: np.ndarray) -> ProfileDistribution:
        check_is_fitted(self, "trunc_var_")
        Xs = self.scaler_.transform(X)                           # (M, F)
        F = Xs.shape[1]
        w = np.exp(self._log_weights(Xs))                        # (M, K)
        S = _full_covariances(self.gmm_)                         # (K, D, D)
        W = _score_map(self.pca_, self.score_scaler_)            # (P, L)
        K = len(self.mu_a_)
        means = np.empty((len(Xs), K, W.shape[1]))               # (M, K, L)
        var = np.empty((K, W.shape[1]))                          # (K, L)
        for k in range(K):
            cond = self.mu_a_[k] + (Xs - self.mu_x_[k]) @ self.coef_[k].T          # (M, P)
            means[:, k] = self.pca_.inverse_transform(self.score_scaler_.inverse_transform(cond))
            cov = S[k, F:, F:] - self.coef_[k] @ S[k, :F, F:]                       # (P, P) Σ_aa − B Σ_xa
            var[k] = np.einsum("il,ij,jl->l", W, cov, W)
        std = np.sqrt(np.maximum(var, 0.0) + self.trunc_var_)    # (K, L)
        return ProfileDistribution(w, means, np.broadcast_to(std, means.shape))
