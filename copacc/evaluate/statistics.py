"""Statistics of a benchmark leaderboard: intervals, paired tests, Holm, ranks, Friedman–Nemenyi.

Setting: K configurations evaluated on the same *units* (events; values already averaged over CV
repeats), each unit labelled with its *stratum* (the data set / seed / driver it belongs to). Units
are aligned across configurations, so comparisons are paired.

* :func:`bootstrap_ci` — the mean over strata of the per-stratum means (each data set weighs the
  same) with a stratified percentile-bootstrap interval (units resampled within their stratum).
* :func:`paired_comparison` — the same for the differences ``a - b`` of two configurations, with
  the two-sided Wilcoxon signed-rank p-value.
* :func:`holm` — Holm–Bonferroni adjusted p-values for a family of comparisons.
* :func:`ranks`, :func:`friedman_nemenyi`, :func:`plot_critical_difference` — average ranks over
  data sets, the Friedman test, the Nemenyi critical difference and its diagram (Demšar, 2006,
  "Statistical comparisons of classifiers over multiple data sets", JMLR 7).

Whether larger is better comes from the metric's name (:func:`direction`); an interval coverage
(``coverage90``) is best nearest its nominal level (:func:`target`), and every ranking orders by
:func:`rank_keys` (smaller is better).

Examples
--------
>>> direction("test/override/mse"), direction("test/all/f1_macro"), direction("test/all/coverage90")
('lower', 'higher', 'target')
>>> holm([0.01, 0.04, 0.03, 0.005]).round(6).tolist()
[0.03, 0.06, 0.06, 0.02]
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import scipy
from scipy import stats

__all__ = ["HIGHER_IS_BETTER", "direction", "target", "better", "rank_keys", "BootstrapResult", "bootstrap_ci",
           "PairedResult", "paired_comparison", "holm", "ranks", "FriedmanResult", "friedman_nemenyi", "nemenyi_q",
           "plot_critical_difference"]

_log = logging.getLogger(__name__)

HIGHER_IS_BETTER = ("corr", "pearson", "accuracy", "f1", "precision", "recall", "ari")
_LOWER_SUFFIXES = ("_err", "_error", "loss")   # beat a higher-is-better prefix: "accuracy_err" is an error
_MAX_CELLS = 1 << 22                             # bootstrap index block: at most ~4M draws (32 MB) at a time
_TIE_DIGITS = 12                                 # significant digits kept in d before ranking (see paired_comparison)
_EXACT_MAX_N = 50                                # exact Wilcoxon null distribution up to this many non-zero d
_TARGET = re.compile(r"^coverage(\d{2})$")         # coverage90: best at 0.90
_SCIPY = tuple(int(x) for x in re.findall(r"\d+", scipy.__version__)[:2])
_ASYMPTOTIC = "asymptotic" if _SCIPY >= (1, 15) else "approx"   # renamed in SciPy 1.15


def direction(metric: str) -> str:
    """``"higher"`` if a larger value of ``metric`` is better, ``"target"`` if the value nearest
    :func:`target` is, else ``"lower"``.

    Decided by the last path element, lower-cased (``"test/override/corr"`` → ``corr``): target for an
    interval coverage ``coverageNN`` (best at NN %); higher if it starts with one of
    :data:`HIGHER_IS_BETTER` (``corr``, ``pearson``, ``accuracy``, ``f1*``, ``precision*``,
    ``recall*``, ``ari*``) and does not end in ``_err`` / ``_error`` / ``loss``; lower otherwise (mse,
    mae, dtw, crps, energy, interval widths, ``*_err``, losses).

    Examples
    --------
    >>> [direction(m) for m in ("test/all/ari_intent", "test/override/peak_accel_err", "dtw", "test/all/crps")]
    ['higher', 'lower', 'lower', 'lower']
    """
    name = _last(metric)
    if _TARGET.match(name):
        return "target"
    if name.endswith(_LOWER_SUFFIXES):
        return "lower"
    return "higher" if name.startswith(HIGHER_IS_BETTER) else "lower"


def _last(metric: str) -> str:
    name = str(metric).strip().rsplit("/", 1)[-1].lower()
    if not name:
        raise ValueError(f"metric name {metric!r} has no last path element")
    return name


def target(metric: str) -> float | None:
    """The best value of a ``"target"`` metric (``coverage90`` → 0.9), None for the others.

    >>> target("test/all/coverage90"), target("test/all/coverage50"), target("test/all/mse")
    (0.9, 0.5, None)
    """
    m = _TARGET.match(_last(metric))
    return int(m.group(1)) / 100.0 if m else None


def better(metric: str) -> str:
    """Which values of ``metric`` are better, in words: ``"lower"``, ``"higher"`` or ``"nearest 0.9"``.

    >>> better("test/all/crps"), better("test/all/coverage90")
    ('lower', 'nearest 0.9')
    """
    d = direction(metric)
    return f"nearest {target(metric):g}" if d == "target" else d


def rank_keys(values: Any, metric: str) -> np.ndarray:
    """``values`` turned so that smaller is better: ``-v`` (higher), ``|v − target|`` (target), ``v`` (lower).

    >>> rank_keys([0.8, 0.95, 0.9], "coverage90").round(2).tolist()
    [0.1, 0.05, 0.0]
    """
    v = np.asarray(values, dtype=float)
    d = direction(metric)
    if d == "target":
        return np.abs(v - target(metric))
    return -v if d == "higher" else v


# --------------------------------------------------------------------------------------- bootstrap
@dataclass(frozen=True)
class BootstrapResult:
    """Stratified mean and its percentile-bootstrap interval at ``level`` over ``n`` units."""

    estimate: float
    low: float
    high: float
    n: int
    level: float


def _values(x: Sequence[float] | np.ndarray, name: str) -> np.ndarray:
    v = np.asarray(x, dtype=float)
    if v.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {v.shape}")
    if v.size == 0:
        raise ValueError(f"{name} is empty: nothing to estimate")
    n_nan = int(np.isnan(v).sum())
    if n_nan:
        raise ValueError(f"{name} has {n_nan} NaN value(s) of {v.size}; drop or impute them first")
    return v


def _strata_codes(strata: Sequence | np.ndarray | None, n: int) -> np.ndarray:
    """Integer code 0..G-1 per unit (one stratum if ``strata`` is None)."""
    if strata is None:
        return np.zeros(n, dtype=np.intp)
    labels = np.asarray(strata, dtype=object)
    if labels.ndim != 1 or len(labels) != n:
        raise ValueError(f"strata must have one label per unit: {len(labels)} labels for {n} values")
    codes, _ = pd.factorize(labels, sort=True)
    if (codes < 0).any():
        raise ValueError(f"strata has {int((codes < 0).sum())} missing label(s)")
    return codes.astype(np.intp)


def _check_options(n_boot: int, level: float) -> None:
    if int(n_boot) != n_boot or n_boot < 1:
        raise ValueError(f"n_boot must be a positive integer, got {n_boot!r}")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must lie in (0, 1), got {level!r}")


def _stratified(v: np.ndarray, codes: np.ndarray, n_boot: int, level: float,
                random_state: int | None) -> tuple[float, float, float]:
    """Estimate and percentile interval of mean_g(mean of stratum g), resampling within strata.

    The estimate goes through the same reduction as the resamples (an identity index row), so a
    constant sample gives ``low == high == estimate`` exactly.
    """
    rng = np.random.default_rng(random_state)
    groups = [v[codes == g] for g in range(int(codes.max()) + 1)]
    est = np.zeros(1)
    boot = np.zeros(n_boot)
    for vg in groups:                                    # a few strata; resamples are vectorised
        ng = len(vg)
        est += vg[np.arange(ng)[None, :]].mean(axis=1)
        block = max(1, _MAX_CELLS // ng)
        for s in range(0, n_boot, block):                # blocks of resamples bound the memory
            m = min(block, n_boot - s)
            boot[s:s + m] += vg[rng.integers(0, ng, size=(m, ng))].mean(axis=1)   # (m, ng) -> (m,)
    est /= len(groups)
    boot /= len(groups)
    low, high = np.quantile(boot, [(1.0 - level) / 2.0, (1.0 + level) / 2.0])
    return float(est[0]), float(low), float(high)


def bootstrap_ci(values: Sequence[float] | np.ndarray, strata: Sequence | np.ndarray | None = None, *,
                 n_boot: int = 2000, level: float = 0.95, random_state: int | None = 0) -> BootstrapResult:
    """Mean over strata of the per-stratum means, with a stratified percentile-bootstrap interval.

    Each stratum (data set) weighs the same whatever its size; with one stratum (``strata=None``)
    this is the plain mean. Each of the ``n_boot`` resamples draws, within every stratum, as many
    units as it holds, with replacement (``numpy.random.default_rng(random_state).integers``); the
    interval is the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of the resampled statistic.

    Parameters
    ----------
    values : array of shape (n,)
        One value per unit. NaN is an error (its count is given).
    strata : array of shape (n,), optional
        The stratum label of each unit.
    n_boot, level, random_state
        Number of resamples, coverage of the interval, seed (same seed, same result).

    Examples
    --------
    >>> r = bootstrap_ci([0.0, 0.0, 10.0, 10.0, 10.0, 10.0], strata=["a", "a", "b", "b", "b", "b"])
    >>> r.estimate, r.low, r.high, r.n
    (5.0, 5.0, 5.0, 6)
    """
    _check_options(n_boot, level)
    v = _values(values, "values")
    est, low, high = _stratified(v, _strata_codes(strata, len(v)), int(n_boot), level, random_state)
    return BootstrapResult(estimate=est, low=low, high=high, n=len(v), level=float(level))


# ---------------------------------------------------------------------------------------- paired
@dataclass(frozen=True)
class PairedResult:
    """Mean paired difference ``a - b`` with its interval, Wilcoxon p-value, units and non-zero d."""

    mean_diff: float
    low: float
    high: float
    p_value: float
    n: int
    n_nonzero: int
    level: float


def _wilcoxon_p(d: np.ndarray, scale: float) -> tuple[float, int]:
    """Two-sided Wilcoxon signed-rank p-value of ``d`` (zeros dropped) and the number of non-zero d.

    ``scale`` is the magnitude of the compared values: d keeps _TIE_DIGITS significant digits of it.
    """
    if scale > 0:        # equal up to roundoff -> equal (ties, or zeros)
        d = np.round(d, _TIE_DIGITS - 1 - math.floor(math.log10(scale)))
    nz = d[d != 0]
    if nz.size == 0:
        return 1.0, 0
    tied = np.unique(np.abs(nz)).size < nz.size
    method = "exact" if nz.size <= _EXACT_MAX_N and not tied else _ASYMPTOTIC
    _log.debug("Wilcoxon on %d non-zero differences (%s ties): method %s", nz.size, "with" if tied else "no", method)
    res = stats.wilcoxon(nz, zero_method="wilcox", correction=False, alternative="two-sided", method=method)
    return float(res.pvalue), int(nz.size)


def paired_comparison(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray,
                      strata: Sequence | np.ndarray | None = None, *, n_boot: int = 2000, level: float = 0.95,
                      random_state: int | None = 0) -> PairedResult:
    """Paired comparison of two configurations on the same units: d = a - b.

    ``mean_diff``, ``low`` and ``high`` are :func:`bootstrap_ci` of d (stratified). ``p_value`` is
    the two-sided Wilcoxon signed-rank test of d (``scipy.stats.wilcoxon``), over all units as
    exchangeable pairs (the strata do not enter the test):

    * zeros: ``zero_method="wilcox"`` — zero differences are dropped (Wilcoxon 1945) and the test
      runs on the ``n_nonzero`` others; all zero gives ``p_value = 1.0``. Before that, d is rounded
      to 12 significant digits of max(|a|, |b|), so differences equal up to floating-point roundoff
      are ties, and roundoff residues of equal values are zeros (the caveat in SciPy's documentation).
    * method: the exact null distribution when ``n_nonzero <= 50`` and no |d| is tied; otherwise
      the normal approximation with the tie correction and no continuity correction (ties make the
      exact distribution wrong; with ties and only a dozen or so non-zero d the approximation is
      rough). Benchmarks over ~10^4 events use the normal approximation. The choice is made here,
      not by SciPy's ``method="auto"``, whose rule changed in SciPy 1.15.

    Mismatched lengths and NaN values are errors.

    Examples
    --------
    >>> r = paired_comparison([1.0, 2.0, 3.0, 4.0, 5.0], [1.5, 2.5, 3.5, 4.5, 5.5])
    >>> r.mean_diff, r.low, r.high, r.n_nonzero, round(r.p_value, 4)
    (-0.5, -0.5, -0.5, 5, 0.0253)
    """
    _check_options(n_boot, level)
    va, vb = _values(a, "a"), _values(b, "b")
    if len(va) != len(vb):
        raise ValueError(f"paired samples must have the same length: len(a) = {len(va)}, len(b) = {len(vb)}")
    d = va - vb
    est, low, high = _stratified(d, _strata_codes(strata, len(d)), int(n_boot), level, random_state)
    p, n_nonzero = _wilcoxon_p(d, float(max(np.abs(va).max(), np.abs(vb).max())))
    return PairedResult(mean_diff=est, low=low, high=high, p_value=p, n=len(d), n_nonzero=n_nonzero,
                        level=float(level))


def holm(p_values: Sequence[float] | np.ndarray) -> np.ndarray:
    """Holm–Bonferroni step-down adjusted p-values, in the original order.

    With the m non-NaN p-values sorted, ``p_(1) <= ... <= p_(m)``, the adjusted value of ``p_(i)``
    is ``min(1, max_{j <= i} (m - j + 1) p_(j))``: monotone in p, capped at 1. NaN entries stay NaN
    and do not count in m. Reject at level α where the adjusted value is ≤ α.

    Examples
    --------
    >>> holm([0.45, 0.01, np.nan, 0.7, 0.4]).round(6).tolist()
    [1.0, 0.04, nan, 1.0, 1.0]
    """
    p = np.asarray(p_values, dtype=float)
    if p.ndim != 1:
        raise ValueError(f"p_values must be one-dimensional, got shape {p.shape}")
    ok = ~np.isnan(p)
    if ((p[ok] < 0) | (p[ok] > 1)).any():
        raise ValueError(f"p-values must lie in [0, 1], got {p[ok][(p[ok] < 0) | (p[ok] > 1)].tolist()}")
    out = np.full(p.shape, np.nan)
    q = p[ok]
    m = q.size
    if m:
        order = np.argsort(q, kind="stable")
        adj = np.minimum(1.0, np.maximum.accumulate((m - np.arange(m)) * q[order]))
        res = np.empty(m)
        res[order] = adj
        out[ok] = res
    return out


# ----------------------------------------------------------------------------------------- ranks
def ranks(means: Mapping[str, float], metric: str) -> dict[str, float]:
    """Rank of each configuration: 1 = best by :func:`direction`, ties share the average rank, NaN last.

    Examples
    --------
    >>> ranks({"a": 0.2, "b": 0.1, "c": 0.2, "d": float("nan")}, "test/override/mse")
    {'a': 2.5, 'b': 1.0, 'c': 2.5, 'd': 4.0}
    >>> ranks({"a": 0.2, "b": 0.9}, "test/all/accuracy")
    {'a': 2.0, 'b': 1.0}
    """
    names = list(means)
    v = np.array([means[k] for k in names], dtype=float)
    ok = ~np.isnan(v)
    r = np.full(len(v), (ok.sum() + 1 + len(v)) / 2.0)     # NaN: tied among themselves, after the rest
    if ok.any():
        r[ok] = stats.rankdata(rank_keys(v[ok], metric), method="average")
    return {k: float(x) for k, x in zip(names, r)}


@dataclass(frozen=True)
class FriedmanResult:
    """Average ranks (best first), Friedman chi-square and p-value, Nemenyi critical difference at ``alpha``.

    ``note`` says why a quantity is NaN, or warns when the Friedman test does not reject.
    """

    avg_ranks: pd.Series
    statistic: float
    p_value: float
    cd: float
    n_datasets: int
    n_configs: int
    note: str = ""
    alpha: float = 0.05


def nemenyi_q(k: int, alpha: float = 0.05) -> float:
    """Demšar's q_α: the studentized range quantile for k means, infinite df, divided by sqrt(2)."""
    return float(stats.studentized_range.ppf(1.0 - alpha, k, np.inf) / np.sqrt(2.0))


def friedman_nemenyi(scores: pd.DataFrame, metric: str, *, alpha: float = 0.05) -> FriedmanResult:
    """Friedman test and Nemenyi critical difference over data sets (Demšar, 2006).

    Parameters
    ----------
    scores : DataFrame of shape (N data sets, k configurations)
        The per-data-set mean of ``metric`` of each configuration; no NaN (a configuration missing
        on a data set has no rank there: drop the data set or the configuration).
    metric : str
        Its name, for :func:`direction` (rank 1 = best; ties share the average rank within a row).
    alpha : float
        Level of the critical difference ``CD = q_α sqrt(k (k + 1) / (6 N))``, where
        ``q_α = studentized_range.ppf(1 - α, k, inf) / sqrt(2)``. Two configurations differ
        significantly when their average ranks differ by at least CD.

    The Friedman statistic and p-value are ``scipy.stats.friedmanchisquare`` (tie-corrected
    chi-square, rough for few data sets: Demšar asks for N > 10 and k > 5); NaN with fewer than 3
    configurations or 2 data sets, as ``note`` says. Demšar applies the Nemenyi test only after the
    Friedman test rejects; ``note`` warns when it does not.

    Examples
    --------
    >>> s = pd.DataFrame({"a": [0.1, 0.2, 0.1, 0.3], "b": [0.2, 0.3, 0.3, 0.4], "c": [0.3, 0.4, 0.2, 0.5]})
    >>> r = friedman_nemenyi(s, "mse")
    >>> r.avg_ranks.to_dict(), r.statistic, round(r.p_value, 4), round(r.cd, 3)
    ({'a': 1.0, 'b': 2.25, 'c': 2.75}, 6.5, 0.0388, 1.657)
    """
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must lie in (0, 1), got {alpha!r}")
    x = scores.astype(float)
    n, k = x.shape
    if n == 0 or k == 0:
        raise ValueError(f"scores needs at least one data set and one configuration, got shape {x.shape}")
    if x.isna().to_numpy().any():
        bad = x.isna().sum()
        raise ValueError(f"scores has NaN (per configuration: {bad[bad > 0].to_dict()}); a configuration "
                         "needs a value on every data set to be ranked")
    keys = rank_keys(x.to_numpy(), metric)                                   # (N, k), smaller is better
    row_ranks = stats.rankdata(keys, method="average", axis=1)                 # (N, k)
    avg = pd.Series(row_ranks.mean(axis=0), index=x.columns, name="avg_rank").sort_values(kind="stable")
    notes = []
    statistic = p_value = float("nan")
    if k < 3:
        notes.append(f"the Friedman test needs at least 3 configurations, got {k}")
    elif n < 2:
        notes.append(f"the Friedman test needs at least 2 data sets, got {n}")
    elif (row_ranks == row_ranks[:, :1]).all():
        notes.append("every configuration ties on every data set: the Friedman statistic is undefined")
    else:
        res = stats.friedmanchisquare(*keys.T)
        statistic, p_value = float(res.statistic), float(res.pvalue)
        if p_value >= alpha:
            notes.append(f"the Friedman test does not reject at alpha = {alpha} (p = {p_value:.3g}): "
                         "the Nemenyi groups are descriptive only")
    cd = nemenyi_q(k, alpha) * math.sqrt(k * (k + 1) / (6.0 * n)) if k >= 2 else float("nan")
    if k < 2:
        notes.append("the critical difference needs at least 2 configurations")
    note = "; ".join(notes)
    if note:
        _log.debug("friedman_nemenyi(%s): %s", metric, note)     # the board's notes carry it to its files
    return FriedmanResult(avg_ranks=avg, statistic=statistic, p_value=p_value, cd=float(cd), n_datasets=int(n),
                          n_configs=int(k), note=note, alpha=float(alpha))


# --------------------------------------------------------------------------------------- diagram
def _cliques(avg: np.ndarray, cd: float) -> list[tuple[int, int]]:
    """Maximal runs (i, j), i < j, of the sorted ranks ``avg`` whose span is less than ``cd``."""
    out, reach = [], 0
    for i in range(len(avg)):
        j = int(np.searchsorted(avg, avg[i] + cd, side="left")) - 1       # last j with avg[j] - avg[i] < cd
        if j > i and j > reach:
            out.append((i, j))
            reach = j
    return out


def plot_critical_difference(result: FriedmanResult, path: Path, title: str = "") -> list[Path]:
    """Critical-difference diagram of ``result``, written as PNG and SVG beside each other.

    The axis of average ranks runs with the best (rank 1) on the right, as in Demšar (2006); each
    configuration hangs from its average rank, labelled with its name and rank, the better half on
    the right. The bar above the axis has the length CD; thick lines join the configurations whose
    average ranks differ by less than CD (not significantly different). Returns the paths written:
    ``path.with_suffix(".png")`` and ``path.with_suffix(".svg")``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = [str(c) for c in result.avg_ranks.index]
    avg = result.avg_ranks.to_numpy(dtype=float)                 # sorted best first
    k = len(avg)
    lo, hi = 1.0, float(max(k, 2))
    pad = 0.02 * (hi - lo)
    n_right = (k + 1) // 2                                       # the better half is labelled on the right
    n_rows = max(n_right, k - n_right)
    groups = _cliques(avg, result.cd) if np.isfinite(result.cd) else []
    y_first = -0.3 - 0.07 * len(groups)                          # first label row, below the group lines
    step = 0.28
    fig = Figure(figsize=(7.0, 1.4 + 0.25 * n_rows + 0.1 * len(groups)))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.set_axis_off()
    ax.set_xlim(hi + 2 * pad, lo - 2 * pad)                      # inverted: rank 1 on the right
    ax.set_ylim(y_first - step * (n_rows - 1) - 0.15, 1.0)
    ax.plot([lo, hi], [0, 0], color="k", lw=1.2)                 # the axis of average ranks, y = 0
    for t in np.arange(1.0, hi + 0.25, 0.5):                     # ticks at ranks, half ticks between
        ax.plot([t, t], [0, 0.08 if t % 1 == 0 else 0.04], color="k", lw=1.0)
        if t % 1 == 0:
            ax.text(t, 0.14, f"{t:.0f}", ha="center", va="bottom", fontsize=9)
    if np.isfinite(result.cd):                                   # the CD bar, from the worst end
        ax.plot([hi, hi - result.cd], [0.62, 0.62], color="k", lw=1.5)
        for xe in (hi, hi - result.cd):
            ax.plot([xe, xe], [0.57, 0.67], color="k", lw=1.0)
        ax.text(hi - result.cd / 2.0, 0.72, f"CD = {result.cd:.2f} (α = {result.alpha:g})",
                ha="center", va="bottom", fontsize=8)
    for c, (i, j) in enumerate(groups):                          # not significantly different
        ax.plot([avg[i] - pad, avg[j] + pad], [-0.12 - 0.07 * c] * 2, color="k", lw=3.5, solid_capstyle="round")
    for i, (name, r) in enumerate(zip(names, avg)):
        right = i < n_right
        y = y_first - step * (i if right else k - 1 - i)
        x_end = lo - pad if right else hi + pad
        ax.plot([r, r, x_end], [0, y, y], color="k", lw=0.8)
        ax.text(x_end, y, f" {name} ({r:.2f})" if right else f"({r:.2f}) {name} ",
                ha="left" if right else "right", va="center", fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    written = [path.with_suffix(".png"), path.with_suffix(".svg")]
    import matplotlib
    with matplotlib.rc_context({"svg.hashsalt": "copacc"}):      # same diagram, same bytes
        for p in written:
            fig.savefig(p, dpi=150, bbox_inches="tight", metadata={"Date": None} if p.suffix == ".svg" else None)
    _log.debug("critical-difference diagram: %s", ", ".join(str(p) for p in written))
    return written
