"""Predictive distributions of acceleration profiles: a Gaussian mixture per event.

A :class:`ProfileDistribution` holds, for each of M events, a mixture of C components over the L
points of the profile: weights ``w`` (M, C), means ``mu`` (M, C, L) and standard deviations
``sigma`` (M, C, L), all in m/s². **Given the component, the profile points are independent**: an
event's profile is drawn by choosing one component ``c ~ w`` for the whole profile, then each point
``a_l ~ N(mu_cl, sigma_cl²)`` independently. This is an honest simplification: the models' errors
are smooth curves, strongly correlated between neighbouring points, and the mixture represents that
correlation only through its components (a mixture of profile *shapes*). Everything per point — the
quantiles, the intervals, their coverage and the CRPS — uses the marginal of point l, which is exact
whatever the correlation; the sampled profiles, the energy score and :meth:`~ProfileDistribution.logpdf`
depend on the independence assumption.

Scores (lower is better; all in m/s²):

* :func:`crps_gaussian` — the CRPS of a Gaussian, closed form (Gneiting & Raftery 2005, Eq. 21):
  ``σ [z (2Φ(z) − 1) + 2φ(z) − 1/√π]``, ``z = (a − μ)/σ``;
* :func:`crps_mixture` — the CRPS of a Gaussian mixture, closed form (Grimit et al. 2006):
  ``Σ_c w_c A(a − μ_c, σ_c²) − ½ Σ_c Σ_d w_c w_d A(μ_c − μ_d, σ_c² + σ_d²)`` with
  ``A(m, s²) = m (2Φ(m/s) − 1) + 2 s φ(m/s)`` (the mean of |Y| for Y ~ N(m, s²));
* :meth:`ProfileDistribution.energy_score` — the energy score of the whole profile
  ``E‖Y − a‖ − ½ E‖Y − Y'‖`` (Gneiting & Raftery 2007) by Monte Carlo, with the RMS norm over the
  profile (the Euclidean norm / √L), so that for L = 1 it is the CRPS.

A ProfilePredictor that returns one (``predict_dist(X) -> ProfileDistribution``) derives from
:class:`PredictiveDistributionMixin`, which owns the public method (input validation, shapes) and
sets the class tag ``predict_dist = True`` (:mod:`copacc.zoo.tags`); :func:`has_predict_dist` asks.

Examples
--------
>>> import numpy as np
>>> d = ProfileDistribution(weights=[[0.5, 0.5]], means=[[[-1.0, 0.0], [1.0, 0.0]]], stds=[[[0.1, 1.0], [0.1, 1.0]]])
>>> d.mean().round(6).tolist()
[[0.0, 0.0]]
>>> d.quantile(0.25).round(3).tolist(), d.quantile(0.975).round(3).tolist()
([[-1.0, -0.674]], [[1.164, 1.96]])
>>> float(np.round(d.coverage([[-1.0, 0.0]], level=0.9)[0], 3))
1.0
>>> round(float(crps_gaussian(0.0, 0.0, 1.0)), 6)                  # (√2 − 1)/√π
0.233695
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from scipy.special import logsumexp, ndtr, ndtri
from sklearn.utils.validation import check_is_fitted

from copacc.zoo.base import check_inputs

__all__ = ["ProfileDistribution", "PredictiveDistributionMixin", "has_predict_dist", "crps_gaussian",
           "crps_mixture", "gaussian"]

_TINY = 1e-12            #: floor of a standard deviation (m/s²) in the formulas: a zero std is a point mass
_MAX_STEPS = 200         #: most steps of the quantile search (it converges in ~5-10; bisection alone needs ~40)
_QUANTILE_TOL = 1e-10    #: the quantile search stops when no estimate moves by more (m/s²)
_NEGLIGIBLE = 1e-12      #: components lighter than this do not widen the quantile bracket
_CDF_TOL = 1e-13         #: ... or where the CDF equals the level to this precision (flat CDFs: any point of the gap)
_SQRT_PI = math.sqrt(math.pi)


def _phi(z: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)


def crps_gaussian(a: Any, mu: Any, sigma: Any) -> np.ndarray:
    """CRPS of ``N(mu, sigma²)`` at the observation ``a`` (broadcast), Gneiting & Raftery's closed form.

    Examples
    --------
    >>> round(float(crps_gaussian(1.0, 1.0, 2.0)), 6) == round(2 * float(crps_gaussian(0.0, 0.0, 1.0)), 6)
    True
    """
    s = np.maximum(np.asarray(sigma, float), _TINY)
    z = (np.asarray(a, float) - np.asarray(mu, float)) / s
    return s * (z * (2.0 * ndtr(z) - 1.0) + 2.0 * _phi(z) - 1.0 / _SQRT_PI)


def _abs_moment(m: np.ndarray, s: np.ndarray) -> np.ndarray:
    """E|Y| for Y ~ N(m, s²): ``m (2Φ(m/s) − 1) + 2 s φ(m/s)``."""
    z = m / s
    return m * (2.0 * ndtr(z) - 1.0) + 2.0 * s * _phi(z)


def crps_mixture(a: Any, weights: Any, mu: Any, sigma: Any) -> np.ndarray:
    """CRPS of a Gaussian mixture at ``a``, Grimit et al.'s (2006) closed form.

    Shapes: ``a`` (..., L), ``weights`` (..., C), ``mu`` and ``sigma`` (..., C, L); returns (..., L).

    Examples
    --------
    >>> bool(abs(crps_mixture([0.5], [1.0], [[0.0]], [[1.0]]) - crps_gaussian(0.5, 0.0, 1.0))[0] < 1e-12)
    True
    """
    a = np.asarray(a, float)[..., None, :]                        # (..., 1, L)
    w = np.asarray(weights, float)                                # (..., C)
    mu = np.asarray(mu, float)                                    # (..., C, L)
    s = np.maximum(np.asarray(sigma, float), _TINY)               # (..., C, L)
    first = np.einsum("...c,...cl->...l", w, _abs_moment(a - mu, s))
    dm = mu[..., :, None, :] - mu[..., None, :, :]                # (..., C, C, L)
    ds = np.sqrt(s[..., :, None, :] ** 2 + s[..., None, :, :] ** 2)
    second = np.einsum("...c,...d,...cdl->...l", w, w, _abs_moment(dm, ds))
    return first - 0.5 * second


class ProfileDistribution:
    """Per event a Gaussian mixture over the profile, independent across points given the component.

    Parameters
    ----------
    weights : array-like of shape (M, C)
        Component weights, non-negative, each row summing to 1 (to within 1e-6; renormalised).
    means : array-like of shape (M, C, L)
        Component means (m/s²).
    stds : array-like broadcastable to (M, C, L)
        Component standard deviations (m/s², >= 0; a zero is treated as 1e-12).

    Examples
    --------
    >>> d = ProfileDistribution([[1.0]], [[[0.0, 1.0, 2.0]]], [[[1.0, 1.0, 1.0]]])
    >>> d.M, d.C, d.L
    (1, 1, 3)
    >>> lo, hi = d.interval(0.9)
    >>> hi.round(4).tolist(), d.width(0.9).round(4).tolist()
    ([[1.6449, 2.6449, 3.6449]], [3.2897])
    >>> d.sample(5, random_state=0).shape
    (5, 1, 3)
    """

    def __init__(self, weights: Any, means: Any, stds: Any) -> None:
        mu = np.asarray(means, dtype=float)
        if mu.ndim != 3:
            raise ValueError(f"means must be (M, C, L), got shape {mu.shape}")
        M, C, L = mu.shape
        w = np.asarray(weights, dtype=float)
        if w.shape != (M, C):
            raise ValueError(f"weights must be (M, C) = ({M}, {C}) to match means {mu.shape}, got shape {w.shape}")
        try:
            s = np.broadcast_to(np.asarray(stds, dtype=float), mu.shape).copy()
        except ValueError:
            raise ValueError(f"stds must be broadcastable to means' shape {mu.shape}, got shape "
                             f"{np.shape(stds)}") from None
        if not (np.isfinite(w).all() and np.isfinite(mu).all() and np.isfinite(s).all()):
            raise ValueError("weights, means and stds must be finite")
        if (w < 0).any():
            raise ValueError("weights must be non-negative")
        tot = w.sum(axis=1)
        if M and np.abs(tot - 1.0).max() > 1e-6:
            raise ValueError(f"each row of weights must sum to 1, got sums in [{tot.min():.6g}, {tot.max():.6g}]")
        if (s < 0).any():
            raise ValueError("stds must be >= 0")
        self.weights = w / tot[:, None] if M else w               # (M, C)
        self.means = mu                                           # (M, C, L)
        self.stds = s                                             # (M, C, L)

    @property
    def M(self) -> int:
        return self.means.shape[0]

    @property
    def C(self) -> int:
        return self.means.shape[1]

    @property
    def L(self) -> int:
        return self.means.shape[2]

    def __repr__(self) -> str:
        return f"ProfileDistribution(M={self.M}, C={self.C}, L={self.L})"

    def _check_obs(self, A: Any) -> np.ndarray:
        A = np.asarray(A, dtype=float)
        if A.ndim == 1 and self.L == 1 and len(A) == self.M:
            A = A[:, None]
        if A.shape != (self.M, self.L):
            raise ValueError(f"observed profiles must be (M, L) = ({self.M}, {self.L}), got shape {A.shape}")
        if not np.isfinite(A).all():
            raise ValueError("observed profiles contain NaN/inf")
        return A

    @staticmethod
    def _check_levels(level: Any) -> np.ndarray:
        """A level (or probability) or a 1-D array of them, each in (0, 1), as a 1-D array."""
        lv = np.atleast_1d(np.asarray(level, dtype=float))
        if lv.ndim != 1 or lv.size == 0 or not ((lv > 0.0) & (lv < 1.0)).all():
            raise ValueError(f"level must lie in (0, 1) (a number or a 1-D array), got {level!r}")
        return lv

    # ---------------------------------------------------------------------------- moments, CDF
    def mean(self) -> np.ndarray:
        """The mixture mean per point (M, L)."""
        return np.einsum("mc,mcl->ml", self.weights, self.means)

    def std(self) -> np.ndarray:
        """The mixture standard deviation per point (M, L) (law of total variance)."""
        second = np.einsum("mc,mcl->ml", self.weights, self.stds ** 2 + self.means ** 2)
        return np.sqrt(np.maximum(second - self.mean() ** 2, 0.0))

    def cdf(self, y: Any) -> np.ndarray:
        """The marginal CDF of each point at ``y`` (..., M, L) -> (..., M, L)."""
        y = np.asarray(y, float)[..., None, :]                    # (..., M, 1, L)
        z = (y - self.means) / np.maximum(self.stds, _TINY)       # (..., M, C, L)
        return (self.weights[..., None] * ndtr(z)).sum(axis=-2)

    def quantile(self, q: Any) -> np.ndarray:
        """The ``q`` quantile of each point's marginal (M, L), ``0 < q < 1``; for an array of Q levels
        (Q, M, L).

        Exact for one component (``μ + σ Φ⁻¹(q)``). For a mixture the CDF is inverted numerically,
        vectorised over levels, events and points: the quantile lies between the components' own
        ``q`` quantiles (at the smallest every component's CDF is <= q, at the largest >= q; components
        of weight below 1e-12 left out), and that bracket is narrowed by Newton steps on the CDF from the
        weighted mean of those quantiles, a step that would leave the bracket replaced by
        bisection (safeguarded Newton), until every estimate has F(x) = q to 1e-13 or moves by less than
        1e-10 m/s². Where the
        CDF is flat at ``q`` (a gap between well-separated components) every point of the gap is a
        ``q`` quantile; the search returns one of them.
        """
        qs = self._check_levels(q)                                # (Q,)
        s = np.maximum(self.stds, _TINY)
        comp = self.means[None] + s[None] * ndtri(qs)[:, None, None, None]                 # (Q, M, C, L)
        if self.C == 1:
            out = comp[:, :, 0]                                                            # (Q, M, L)
        else:
            live = (self.weights > _NEGLIGIBLE)[None, :, :, None]                          # (1, M, C, 1)
            lo = np.where(live, comp, np.inf).min(axis=2)                                  # (Q, M, L)
            hi = np.where(live, comp, -np.inf).max(axis=2)
            start = np.einsum("mc,qmcl->qml", self.weights, comp)                          # inside [lo, hi]
            out = self._invert_cdf(qs[:, None, None], lo, hi, np.clip(start, lo, hi), 1.0 / s)
        return out[0] if np.ndim(q) == 0 else out

    def _invert_cdf(self, q: np.ndarray, lo: np.ndarray, hi: np.ndarray, x: np.ndarray,
                    inv_s: np.ndarray) -> np.ndarray:
        """Safeguarded Newton for F(x) = q in [lo, hi] from ``x`` (each (Q, M, L)); ``inv_s`` = 1/σ (M, C, L)."""
        w = self.weights[:, :, None]                              # (M, C, 1)
        for _ in range(_MAX_STEPS):
            z = (x[..., None, :] - self.means) * inv_s           # (Q, M, C, L)
            g = (w * ndtr(z)).sum(axis=-2) - q                   # F(x) − q
            f = (w * inv_s * np.exp(-0.5 * z * z)).sum(axis=-2) / math.sqrt(2.0 * math.pi)   # F'(x)
            lo = np.where(g < 0, x, lo)
            hi = np.where(g < 0, hi, x)
            with np.errstate(divide="ignore", invalid="ignore"):
                newton = x - g / f
            ok = (f > 0) & (newton > lo) & (newton < hi)
            done = np.abs(g) <= _CDF_TOL                         # F(x) = q to precision: x is a quantile
            nxt = np.where(done, x, np.where(ok, newton, 0.5 * (lo + hi)))
            moved = np.abs(nxt - x).max(initial=0.0)
            x = nxt
            if moved <= _QUANTILE_TOL:
                break
        return x

    def interval(self, level: Any = 0.9) -> tuple[np.ndarray, np.ndarray]:
        """The central ``level`` interval of each point: quantiles (1 − level)/2 and (1 + level)/2, each
        (M, L); for an array of Q levels each (Q, M, L)."""
        lv = self._check_levels(level)
        both = self.quantile(np.concatenate([(1.0 - lv) / 2.0, (1.0 + lv) / 2.0]))       # (2Q, M, L)
        lo, hi = both[:len(lv)], both[len(lv):]
        return (lo[0], hi[0]) if np.ndim(level) == 0 else (lo, hi)

    def coverage(self, A: Any, level: Any = 0.9) -> np.ndarray:
        """Per event, the share of the L points of the observed profile ``A`` (M, L) inside the central
        ``level`` interval (M,) (for an array of Q levels (Q, M)); a calibrated distribution averages
        ``level`` over events."""
        A = self._check_obs(A)
        lo, hi = self.interval(level)
        return ((A >= lo) & (A <= hi)).mean(axis=-1)

    def width(self, level: Any = 0.9) -> np.ndarray:
        """Per event, the mean width of the central ``level`` intervals over the points (M,) (for an
        array of Q levels (Q, M)), m/s²."""
        lo, hi = self.interval(level)
        return (hi - lo).mean(axis=-1)

    # ---------------------------------------------------------------------------- sampling, scores
    def sample(self, n: int, random_state: Any = None) -> np.ndarray:
        """``n`` profiles per event (n, M, L): one component per profile, then independent points.

        ``random_state``: None, an int or a :class:`numpy.random.Generator` (same seed, same draws).
        """
        if int(n) != n or n < 1:
            raise ValueError(f"n must be a positive integer, got {n!r}")
        rng = np.random.default_rng(random_state)
        u = rng.random((int(n), self.M))                          # (n, M)
        cw = np.cumsum(self.weights, axis=1)                      # (M, C)
        comp = np.minimum((u[:, :, None] > cw[None]).sum(axis=2), self.C - 1)   # (n, M)
        rows = np.arange(self.M)[None, :]
        z = rng.standard_normal((int(n), self.M, self.L))         # (n, M, L)
        return self.means[rows, comp] + self.stds[rows, comp] * z

    def crps(self, A: Any) -> np.ndarray:
        """Per event, the mean over the points of the CRPS of each point's marginal (M,), m/s².

        Closed forms: :func:`crps_gaussian` for one component, :func:`crps_mixture` otherwise.
        """
        A = self._check_obs(A)
        if self.C == 1:
            return crps_gaussian(A, self.means[:, 0], self.stds[:, 0]).mean(axis=1)
        return crps_mixture(A, self.weights, self.means, self.stds).mean(axis=1)

    def energy_score(self, A: Any, n_samples: int = 100, random_state: Any = None) -> np.ndarray:
        """Per event, the energy score of the whole profile (M,), m/s², by Monte Carlo.

        ``ES = mean_i ‖y_i − a‖ − ½ mean_{i≠j} ‖y_i − y_j‖`` over ``n_samples`` sampled profiles
        (:meth:`sample`), with ``‖v‖ = sqrt(mean_l v_l²)`` (the RMS over the profile, so that for L = 1
        the energy score is the CRPS). Depends on the independence of the points given the component.
        """
        from scipy.spatial.distance import pdist
        A = self._check_obs(A)
        if int(n_samples) < 2:
            raise ValueError(f"n_samples must be >= 2, got {n_samples!r}")
        Y = self.sample(int(n_samples), random_state)             # (n, M, L)
        root_l = math.sqrt(self.L)
        out = np.empty(self.M)
        for m in range(self.M):
            to_obs = np.sqrt(((Y[:, m] - A[m]) ** 2).sum(axis=1)).mean()
            spread = pdist(Y[:, m]).mean()                        # over the n (n − 1) / 2 pairs
            out[m] = (to_obs - 0.5 * spread) / root_l
        return out

    def logpdf(self, A: Any) -> np.ndarray:
        """Per event, the log density of the whole observed profile (M,) (points independent given the
        component): ``log Σ_c w_c Π_l N(a_l; μ_cl, σ_cl²)``."""
        A = self._check_obs(A)
        s = np.maximum(self.stds, _TINY)
        z = (A[:, None, :] - self.means) / s                      # (M, C, L)
        comp = -0.5 * (z * z).sum(axis=2) - np.log(s).sum(axis=2) - 0.5 * self.L * math.log(2.0 * math.pi)
        with np.errstate(divide="ignore"):
            return logsumexp(np.log(self.weights) + comp, axis=1)


def gaussian(mean: Any, std: Any) -> ProfileDistribution:
    """A one-component distribution: means (M, L), stds broadcastable to (M, L).

    Examples
    --------
    >>> gaussian(np.zeros((2, 3)), np.ones(3)).stds.shape
    (2, 1, 3)
    """
    mu = np.asarray(mean, float)
    if mu.ndim != 2:
        raise ValueError(f"mean must be (M, L), got shape {mu.shape}")
    s = np.broadcast_to(np.asarray(std, float), mu.shape)
    return ProfileDistribution(np.ones((len(mu), 1)), mu[:, None, :], s[:, None, :])


class PredictiveDistributionMixin:
    """Owns ``predict_dist`` for a ProfilePredictor whose subclass writes ``_predict_dist(X, **kw)``.

    Put it first among the bases (``class M(PredictiveDistributionMixin, BaseProfilePredictor)``); it
    sets the class tag ``predict_dist = True``. ``predict_dist`` validates ``X`` as ``predict`` does and
    checks the returned distribution has one row per context and the fitted L.
    """

    _tags: ClassVar[dict[str, Any]] = {"predict_dist": True}

    def predict_dist(self, X: Any, **kw: Any) -> ProfileDistribution:
        """The predictive distribution of the profiles of contexts ``X`` (M, F): M events, the fitted L."""
        check_is_fitted(self, "L_")
        X, _ = check_inputs(X, n_features=self.n_features_in_, estimator=self)
        dist = self._predict_dist(X, **kw)
        if (dist.M, dist.L) != (len(X), self.L_):
            raise RuntimeError(f"{type(self).__name__}._predict_dist returned {dist!r} for {len(X)} contexts "
                               f"and L = {self.L_}")
        return dist

    def _predict_dist(self, X: np.ndarray, **kw: Any) -> ProfileDistribution:
        raise NotImplementedError


def has_predict_dist(model: Any) -> bool:
    """Whether ``model`` (an instance or class) returns a predictive distribution (its tag ``predict_dist``).

    Examples
    --------
    >>> from copacc.zoo.probabilistic import GprProfile
    >>> has_predict_dist(GprProfile()), has_predict_dist(object())
    (True, False)
    """
    from copacc.zoo.tags import class_tags
    return bool(class_tags(model).get("predict_dist")) and callable(getattr(model, "predict_dist", None))
