"""Counterfactual validation on forced-ACC contexts: the paper's Section V-C/V-D, measured.

In a forced-ACC trip the driver could not override, so what they *would* have wanted is not in the
log. Three pieces make the paper's argument checkable:

* **Potential-override contexts** (:class:`PotentialOverrideRule`). The rule is learnt from the
  override events' contexts only: on each of ``features`` (default ``speed_deficit``,
  ``time_headway``, ``rel_speed``: how much slower than wanted, how close, how fast closing) the
  central ``1 - 2 quantile`` range of the override events (default 5 %–95 %). A forced-ACC event
  whose context lies inside that box on every feature is a *potential override*: the context
  "mathematically matches the thresholds of actual override events" (paper, Section V-D). A context
  with a missing feature is not selected, and counted.
* **Distributional comparison** (:func:`compare_groups`): per group (``baseline``: the ACC's executed
  profiles on the potential-override events; ``override``: the actual override profiles;
  ``predicted``: the model on the baseline contexts) the kinematic descriptors of
  :mod:`copacc.data.profiles`, and for each group against the actual overrides the 1-Wasserstein
  distance and the two-sample Kolmogorov–Smirnov statistic, each with a percentile bootstrap
  interval (both groups resampled independently).
* **Context-matched pairs** (:func:`matched_pairs`): forced-ACC / override pairs nearest in
  standardised context space — the root-mean-square difference of the z-scored ``features``
  (z-scores over both sets pooled), one-to-one, greedily from the closest, at most ``max_distance``.
* **Against the truth** (:func:`truth_errors`, twin only): every candidate profile and the driver's
  desired profile on a common physical-time window ``[0, H]`` after t0, with ``H`` the shorter of
  the event's and the predicted duration (the truth is known only over the event's window; a
  prediction only over its own duration); the metrics of :mod:`copacc.evaluate.metrics` on it.

Examples
--------
>>> import numpy as np
>>> X = np.array([[1.0, 2.0, 0.0], [2.0, 1.5, -1.0], [3.0, 1.0, -2.0]])
>>> rule = PotentialOverrideRule(features=("a", "b"), quantile=0.0).fit(X, ("a", "b", "c"))
>>> rule.select(np.array([[2.5, 1.2, 9.0], [4.0, 1.2, 0.0]])).tolist()
[True, False]
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.stats import ks_2samp, wasserstein_distance

from copacc.data.profiles import DESCRIPTOR_NAMES, descriptors
from copacc.evaluate.metrics import profile_metrics

__all__ = ["PotentialOverrideRule", "ValidationConfig", "compare_groups", "wasserstein_rows", "ks_rows", "group_descriptors", "matched_pairs",
           "on_window", "truth_errors", "GROUPS", "RULE_FEATURES", "PAIR_FEATURES"]

_log = logging.getLogger(__name__)

#: the three groups of the distributional validation, the reference (actual overrides) in the middle
GROUPS = ("baseline", "override", "predicted")
#: default features of the potential-override rule
RULE_FEATURES = ("speed_deficit", "time_headway", "rel_speed")
#: default features of the context matching: the kinematic state at t0
PAIR_FEATURES = ("ego_speed", "rel_speed", "distance", "speed_deficit", "time_headway", "inverse_ttc")


@dataclass
class ValidationConfig:
    """Settings of ``copacc.cli.validate`` (``conf/validate/default.yaml``)."""

    rule_features: list[str] = field(default_factory=lambda: list(RULE_FEATURES))
    rule_quantile: float = 0.05          #: the box spans the override events' [q, 1 - q] quantiles
    pair_features: list[str] = field(default_factory=lambda: list(PAIR_FEATURES))
    pair_max_distance: float = 0.5       #: RMS z-score difference of a matched pair, at most
    n_pairs: int = 3                     #: pairs in the figure (the paper shows three)
    n_boot: int = 1000                   #: bootstrap resamples of the distances
    level: float = 0.95                  #: bootstrap interval level
    baselines: list[str] = field(default_factory=lambda: ["mean", "ridge", "knn", "gpr", "gmr", "mlp"])

    def __post_init__(self) -> None:
        if not 0.0 <= self.rule_quantile < 0.5:
            raise ValueError(f"validate.rule_quantile = {self.rule_quantile!r} is invalid: expected 0 <= q < 0.5")
        if not self.pair_max_distance > 0:
            raise ValueError(f"validate.pair_max_distance = {self.pair_max_distance!r} is invalid: expected > 0")
        if int(self.n_boot) < 10 or not 0.5 < self.level < 1.0:
            raise ValueError(f"validate.n_boot = {self.n_boot!r} / validate.level = {self.level!r} invalid: "
                             "expected n_boot >= 10 and 0.5 < level < 1")


def _columns(names: Sequence[str], wanted: Sequence[str], key: str) -> np.ndarray:
    names = list(names)
    missing = [f for f in wanted if f not in names]
    if missing or not wanted:
        raise ValueError(f"{key}: unknown or no features {missing or list(wanted)}; the context features are {names}")
    return np.array([names.index(f) for f in wanted])


class PotentialOverrideRule:
    """The box of the override events' contexts (module docstring); ``fit`` on override contexts only.

    Parameters
    ----------
    features : sequence of str
        Context features the box spans.
    quantile : float
        The box on each feature is ``[quantile, 1 - quantile]`` of the override events.
    """

    def __init__(self, features: Sequence[str] = RULE_FEATURES, quantile: float = 0.05) -> None:
        self.features = features
        self.quantile = quantile

    def fit(self, X_override: np.ndarray, feature_names: Sequence[str]) -> PotentialOverrideRule:
        X = np.asarray(X_override, float)
        self.columns_ = _columns(feature_names, list(self.features), "validate.rule_features")
        Z = X[:, self.columns_]
        if len(Z) < 2:
            raise ValueError(f"the potential-override rule needs >= 2 override events, got {len(Z)}")
        self.lo_ = np.nanquantile(Z, self.quantile, axis=0)
        self.hi_ = np.nanquantile(Z, 1.0 - self.quantile, axis=0)
        self.n_fit_ = len(Z)
        return self

    def select(self, X: np.ndarray) -> np.ndarray:
        """Bool mask of the contexts inside the box (a missing feature: not selected, logged)."""
        Z = np.asarray(X, float)[:, self.columns_]
        finite = np.all(np.isfinite(Z), axis=1)
        if (~finite).any():
            _log.warning("potential-override rule: %d context(s) with a missing feature are not selected",
                         int((~finite).sum()))
        with np.errstate(invalid="ignore"):
            inside = np.all((Z >= self.lo_) & (Z <= self.hi_), axis=1)
        return inside & finite

    def describe(self) -> str:
        """The rule as one sentence of thresholds."""
        parts = [f"{lo:.3g} <= {f} <= {hi:.3g}" for f, lo, hi in zip(self.features, self.lo_, self.hi_)]
        return (f"{' and '.join(parts)} (the {self.quantile:.0%}-{1 - self.quantile:.0%} range of "
                f"{self.n_fit_} override events on each feature)")


def group_descriptors(profiles: np.ndarray, durations_s: np.ndarray) -> pd.DataFrame:
    """Velocity gained, peak acceleration and maximum jerk of each profile, one row per profile."""
    return pd.DataFrame([descriptors(p, d) for p, d in zip(profiles, durations_s)], columns=list(DESCRIPTOR_NAMES))


def _interval(x: np.ndarray, level: float) -> tuple[float, float]:
    a = (1.0 - level) / 2.0
    return float(np.quantile(x, a)), float(np.quantile(x, 1.0 - a))


def wasserstein_rows(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """1-Wasserstein distance between the empirical distributions of each row pair, ``(B, n)`` and
    ``(B, m)`` -> ``(B,)``: the integral of |Q_x(u) - Q_y(u)| over the quantile level u, exact (the
    quantile functions are steps at k/n and k/m). Equals :func:`scipy.stats.wasserstein_distance` row by row."""
    xs, ys = np.sort(X, axis=1), np.sort(Y, axis=1)
    n, m = xs.shape[1], ys.shape[1]
    u = np.unique(np.concatenate([np.arange(n + 1) / n, np.arange(m + 1) / m]))
    mid = (u[:-1] + u[1:]) / 2
    ix, iy = np.minimum((mid * n).astype(int), n - 1), np.minimum((mid * m).astype(int), m - 1)
    return np.abs(xs[:, ix] - ys[:, iy]) @ np.diff(u)


def ks_rows(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Two-sample Kolmogorov–Smirnov statistic of each row pair (ties handled): ``(B, n)``, ``(B, m)`` -> ``(B,)``.
    Equals ``scipy.stats.ks_2samp(x, y).statistic`` row by row."""
    n, m = X.shape[1], Y.shape[1]
    Z = np.concatenate([X, Y], axis=1)
    order = np.argsort(Z, axis=1, kind="stable")
    z = np.take_along_axis(Z, order, axis=1)
    is_x = order < n
    diff = np.abs(np.cumsum(is_x, axis=1) / n - np.cumsum(~is_x, axis=1) / m)
    last = np.concatenate([z[:, :-1] != z[:, 1:], np.ones((len(z), 1), bool)], axis=1)   # after every tied run
    return np.max(np.where(last, diff, 0.0), axis=1)


def compare_groups(groups: Mapping[str, pd.DataFrame], reference: str = "override", n_boot: int = 1000,
                   level: float = 0.95, seed: int = 0) -> dict[str, float]:
    """Descriptor summaries of every group and each group's distances to ``reference``.

    Keys ``validate/<group>/<quantity>`` (mean), ``.../median_<quantity>``, ``.../n_events``, and for each
    group but the reference ``.../wasserstein_<quantity>`` and ``.../ks_<quantity>`` with ``_lo`` / ``_hi``
    bootstrap bounds and ``.../ks_pvalue_<quantity>``.
    """
    rng = np.random.default_rng(seed)
    ref = groups[reference]
    out: dict[str, float] = {}
    for g, df in groups.items():
        out[f"validate/{g}/n_events"] = float(len(df))
        for q in DESCRIPTOR_NAMES:
            x = df[q].to_numpy(float)
            x = x[np.isfinite(x)]
            out[f"validate/{g}/{q}"] = float(np.mean(x)) if len(x) else float("nan")
            out[f"validate/{g}/median_{q}"] = float(np.median(x)) if len(x) else float("nan")
            y = ref[q].to_numpy(float)
            y = y[np.isfinite(y)]
            if g == reference or len(x) < 2 or len(y) < 2:
                continue
            ks = ks_2samp(x, y)
            out[f"validate/{g}/wasserstein_{q}"] = float(wasserstein_distance(x, y))
            out[f"validate/{g}/ks_{q}"] = float(ks.statistic)
            out[f"validate/{g}/ks_pvalue_{q}"] = float(ks.pvalue)
            xb = x[rng.integers(0, len(x), (n_boot, len(x)))]      # (B, n) resamples of each group
            yb = y[rng.integers(0, len(y), (n_boot, len(y)))]
            for name, arr in (("wasserstein", wasserstein_rows(xb, yb)), ("ks", ks_rows(xb, yb))):
                lo, hi = _interval(arr, level)
                out[f"validate/{g}/{name}_{q}_lo"], out[f"validate/{g}/{name}_{q}_hi"] = lo, hi
    return out


def matched_pairs(X_a: np.ndarray, X_b: np.ndarray, feature_names: Sequence[str], features: Sequence[str],
                  max_distance: float, n_pairs: int) -> pd.DataFrame:
    """One-to-one nearest pairs (row of ``X_a``, row of ``X_b``) in standardised context space.

    Returns columns ``a``, ``b`` (row positions) and ``distance`` (RMS z-score difference), closest first.
    """
    cols = _columns(feature_names, list(features), "validate.pair_features")
    A, B = np.asarray(X_a, float)[:, cols], np.asarray(X_b, float)[:, cols]
    pooled = np.vstack([A, B])
    mu, sd = np.nanmean(pooled, axis=0), np.nanstd(pooled, axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    Za, Zb = (A - mu) / sd, (B - mu) / sd
    D = np.sqrt(np.mean((Za[:, None, :] - Zb[None, :, :]) ** 2, axis=2))   # (n_a, n_b)
    D = np.where(np.isfinite(D), D, np.inf)
    rows = []
    used_a, used_b = set(), set()
    for flat in np.argsort(D, axis=None, kind="stable"):
        i, j = divmod(int(flat), D.shape[1])
        if D[i, j] > max_distance or len(rows) == n_pairs:
            break
        if i in used_a or j in used_b:
            continue
        used_a.add(i)
        used_b.add(j)
        rows.append((i, j, float(D[i, j])))
    return pd.DataFrame(rows, columns=["a", "b", "distance"])


def on_window(profiles: np.ndarray, durations_s: np.ndarray, horizon_s: np.ndarray, L: int = 100) -> np.ndarray:
    """Each profile (normalised time over its duration) at ``L`` points of physical time ``[0, horizon]``."""
    P = np.asarray(profiles, float)
    grid = np.linspace(0.0, 1.0, P.shape[1])
    out = np.empty((len(P), L))
    for i, (p, d, h) in enumerate(zip(P, durations_s, horizon_s)):
        if not h <= d + 1e-9:
            raise ValueError(f"window of {h} s is longer than the profile's duration {d} s (row {i})")
        out[i] = np.interp(np.linspace(0.0, h, L) / d, grid, p)
    return out


def truth_errors(desired: np.ndarray, event_durations_s: np.ndarray, candidates: Mapping[str, np.ndarray],
                 predicted_durations_s: np.ndarray) -> tuple[dict[str, dict[str, np.ndarray]], np.ndarray]:
    """Errors of each candidate against the driver's desired profile on the common window (module docstring).

    ``candidates`` maps a name to profiles ``(N, L)``: ``"acc"`` spans the event's own duration, every
    other candidate the predicted duration. Returns per-candidate per-event metric arrays and the windows (s).
    """
    H = np.minimum(event_durations_s, predicted_durations_s)
    want = on_window(desired, event_durations_s, H)
    out = {}
    for name, P in candidates.items():
        dur = event_durations_s if name == "acc" else predicted_durations_s
        out[name] = profile_metrics(want, on_window(P, dur, H), H)
    return out, H
