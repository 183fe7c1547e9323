"""Fleet evaluation: per-driver splits, the population prior, the learning curve and its break-even.

Three ways to serve a driver, each scored on that driver's held-out events:

* **personal** — the model fitted on the driver's own first ``n`` training events;
* **population** — the model fitted on the *other* drivers (drivers are split into folds; a driver's
  population model never saw any of its events: the cold start of a new driver);
* **prior** — the population's prediction plus the driver's mean residual profile, shrunk towards
  zero by partial pooling (a random-intercept profile per driver; Gelman & Hill 2007, *Data Analysis
  Using Regression and Multilevel/Hierarchical Models*, ch. 12; the empirical-Bayes estimate of
  Efron & Morris 1975). At profile point j, with within-driver residual variance σ²_j and the
  variance τ²_j of true driver offsets across the fleet,

      â_d(x) = pop(x) + w_j(n) · r̄_dj,    w_j(n) = n τ²_j / (n τ²_j + σ²_j),

  so a driver with few events keeps the population's profile and one with many gets their own
  offset. σ² and τ² are method-of-moments estimates over the fleet's training residuals under the
  leave-fold-out population models (:func:`shrinkage_prior`); no test event enters them.

The learning curve (:func:`learning_curve`) is the mean over drivers of a test metric per variant
and training size ``n``, with a percentile-bootstrap interval over drivers, and the paired
difference personal − population per driver; the **break-even** (:func:`break_even`) is the
smallest ``n`` whose whole interval of that difference lies below zero (personal is better).

Examples
--------
>>> import numpy as np
>>> R = {"a": np.ones((4, 3)), "b": -np.ones((4, 3))}      # two drivers, offsets +1 and -1, no noise: tau2 = Var(+1, -1) = 2
>>> p = shrinkage_prior(R)
>>> p.tau2.round(3).tolist(), p.sigma2.round(3).tolist(), p.weight(4).round(3).tolist()
([2.0, 2.0, 2.0], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0])
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from copacc.evaluate.metrics import PROFILE_METRICS, profile_metrics
from copacc.evaluate.statistics import bootstrap_ci, direction, paired_comparison

__all__ = ["VARIANTS", "DriverSplit", "split_driver", "driver_folds", "ShrinkagePrior", "shrinkage_prior",
           "subset_metrics", "size_order", "learning_curve", "break_even", "plot_learning_curve"]

VARIANTS = ("personal", "population", "prior")


@dataclass(frozen=True)
class DriverSplit:
    """Row indices (into the EventSet) of one driver: ``train`` in a seeded random order (the first
    ``n`` are the curve's training set of size ``n``, so sets are nested) and ``test``."""

    driver: str
    train: np.ndarray
    test: np.ndarray


def split_driver(driver: str, rows: np.ndarray, mode: np.ndarray, test_size: float, seed: int) -> DriverSplit:
    """Split one driver's events (``rows``, their ``mode``) into training and test, stratified by mode.

    Every mode with at least 2 events puts ``round(test_size * count)`` (at least 1) in the test set;
    the training order is a seeded permutation.

    Examples
    --------
    >>> s = split_driver("d0", np.arange(10), np.array(["manual"] * 6 + ["override"] * 4), 0.5, seed=0)
    >>> len(s.train), len(s.test), sorted(set(s.train) | set(s.test)) == list(range(10))
    (5, 5, True)
    """
    rng = np.random.default_rng(seed)
    train, test = [], []
    for m in sorted(set(mode.tolist())):
        r = rows[mode == m]
        r = r[rng.permutation(len(r))]
        k = 0 if len(r) < 2 else max(1, int(round(test_size * len(r))))
        test.append(r[:k])
        train.append(r[k:])
    tr = np.concatenate(train)
    return DriverSplit(driver, tr[rng.permutation(len(tr))], np.sort(np.concatenate(test)))


def driver_folds(drivers: Sequence[str], n_folds: int, seed: int) -> dict[str, int]:
    """Assign drivers to ``n_folds`` folds (seeded, balanced): a driver's population model is fitted
    on the drivers of the other folds.

    Examples
    --------
    >>> f = driver_folds(["a", "b", "c", "d", "e"], 2, seed=0)
    >>> sorted(f.values()).count(0), sorted(f.values()).count(1)
    (3, 2)
    """
    if n_folds < 2:
        raise ValueError(f"config key 'fleet.population_folds': {n_folds}, expected an integer >= 2")
    if len(drivers) < n_folds:
        raise ValueError(f"{len(drivers)} driver(s) for {n_folds} population folds: a fleet needs at least "
                         f"fleet.population_folds drivers (a twin fleet: twin.n_drivers=100)")
    order = np.random.default_rng(seed).permutation(len(drivers))
    return {drivers[i]: int(j % n_folds) for j, i in enumerate(order)}


@dataclass(frozen=True)
class ShrinkagePrior:
    """Per-point within-driver residual variance ``sigma2`` (L,) and between-driver variance ``tau2`` (L,)."""

    sigma2: np.ndarray
    tau2: np.ndarray

    def weight(self, n: int) -> np.ndarray:
        """Shrinkage weight (L,) of a driver mean over ``n`` events: n τ² / (n τ² + σ²) (0 when τ² = 0)."""
        num = n * self.tau2
        den = num + self.sigma2
        return np.divide(num, den, out=np.zeros_like(num), where=den > 0)

    def offset(self, residuals: np.ndarray) -> np.ndarray:
        """The driver's shrunk offset profile (L,) from its training residuals (n, L)."""
        residuals = np.asarray(residuals, float)
        if len(residuals) == 0:
            return np.zeros_like(self.tau2)
        return self.weight(len(residuals)) * residuals.mean(axis=0)


def shrinkage_prior(residuals: Mapping[str, np.ndarray]) -> ShrinkagePrior:
    """Method-of-moments σ² and τ² from each driver's training residuals under the population model.

    σ²_j is the pooled within-driver variance (ddof 1); τ²_j = max(0, Var_d(r̄_dj) − mean_d(σ²_j / n_d))
    (the spread of the driver means less what their sampling noise explains).

    Parameters
    ----------
    residuals : mapping driver -> array (n_d, L)
        Training profiles minus the driver's population prediction (m/s²).
    """
    R = [np.asarray(r, float) for r in residuals.values() if len(r) >= 2]
    if len(R) < 2:
        raise ValueError(f"the population prior needs at least 2 drivers with >= 2 training events, got {len(R)}")
    dof = sum(len(r) - 1 for r in R)
    sigma2 = sum(((r - r.mean(axis=0)) ** 2).sum(axis=0) for r in R) / dof
    means = np.stack([r.mean(axis=0) for r in R])
    noise = np.mean([sigma2 / len(r) for r in R], axis=0)
    tau2 = np.maximum(0.0, means.var(axis=0, ddof=1) - noise)
    return ShrinkagePrior(sigma2=sigma2, tau2=tau2)


def subset_metrics(A: np.ndarray, A_hat: np.ndarray, durations_s: np.ndarray, mode: np.ndarray) -> dict[str, float]:
    """``test/<subset>/<metric>`` means (subsets all, override, manual) and ``test/<subset>/n_events``,
    the keys of the training protocol."""
    per = profile_metrics(A, A_hat, durations_s)
    out: dict[str, float] = {}
    for subset in ("all", "override", "manual"):
        m = np.ones(len(mode), bool) if subset == "all" else (mode == subset)
        out[f"test/{subset}/n_events"] = float(m.sum())
        for k in PROFILE_METRICS:
            v = per[k][m]
            v = v[np.isfinite(v)]
            out[f"test/{subset}/{k}"] = float(v.mean()) if len(v) else float("nan")
    return out


def size_order(sizes: Sequence[str]) -> list[str]:
    """Curve sizes in order: the numbers ascending, then ``"all"``.

    Examples
    --------
    >>> size_order(["all", "20", "5"])
    ['5', '20', 'all']
    """
    nums = sorted({str(s) for s in sizes if str(s) != "all"}, key=int)
    return nums + (["all"] if "all" in {str(s) for s in sizes} else [])


def learning_curve(rows: pd.DataFrame, metric: str, *, n_boot: int = 2000, level: float = 0.95,
                   seed: int = 0) -> pd.DataFrame:
    """Mean ``metric`` per (variant, size) over drivers with its bootstrap interval, and the paired
    difference to the population model per size.

    Parameters
    ----------
    rows : DataFrame
        One row per (driver, variant, size): columns ``driver``, ``variant``, ``size`` (``"5"``, ...,
        ``"all"``; the population's rows have size ``"-"``: it does not depend on the driver's data),
        ``n_train`` and ``metric`` (NaN where that fit failed; sizes above a driver's training count
        are absent).
    metric : str
        A column of ``rows``, e.g. ``test/override/mse``.

    Returns
    -------
    DataFrame
        Columns ``variant, size, n_train, n_drivers, mean, low, high, diff, diff_low, diff_high,
        p_value``, in size order; ``n_train`` is the median training count of the drivers at that
        size; the ``diff*`` columns are the mean over drivers of (variant − population) with its
        interval (NaN for the population, whose row is repeated on every size).
    """
    pop = rows[rows["variant"] == "population"].drop_duplicates("driver").set_index("driver")[metric].dropna()
    sizes = size_order(rows.loc[rows["variant"] != "population", "size"].unique())
    out = []
    for variant in [v for v in VARIANTS if v != "population"]:
        for size in sizes:
            g = rows[(rows["variant"] == variant) & (rows["size"] == size)].set_index("driver")
            n_train = float(g["n_train"].median()) if len(g) else float("nan")
            v = g[metric].dropna()
            v = v[v.index.isin(pop.index)]
            rec = {"variant": variant, "size": size, "n_train": n_train, "n_drivers": len(v)}
            if len(v) >= 2:
                ci = bootstrap_ci(v.to_numpy(), n_boot=n_boot, level=level, random_state=seed)
                pc = paired_comparison(v.to_numpy(), pop.loc[v.index].to_numpy(), n_boot=n_boot, level=level,
                                       random_state=seed)
                rec.update(mean=ci.estimate, low=ci.low, high=ci.high, diff=pc.mean_diff, diff_low=pc.low,
                           diff_high=pc.high, p_value=pc.p_value)
            out.append(rec)
    if len(pop) >= 2:
        ci = bootstrap_ci(pop.to_numpy(), n_boot=n_boot, level=level, random_state=seed)
        per = {r["size"]: r["n_train"] for r in out if r["variant"] == "personal"}
        for size in sizes:
            out.append({"variant": "population", "size": size, "n_train": per.get(size, float("nan")),
                        "n_drivers": len(pop), "mean": ci.estimate, "low": ci.low, "high": ci.high})
    cols = ["variant", "size", "n_train", "n_drivers", "mean", "low", "high", "diff", "diff_low", "diff_high", "p_value"]
    df = pd.DataFrame(out).reindex(columns=cols)
    df["_o"] = df["size"].map({s: i for i, s in enumerate(sizes)})
    df["_v"] = df["variant"].map({v: i for i, v in enumerate(VARIANTS)})
    return df.sort_values(["_v", "_o"]).drop(columns=["_o", "_v"]).reset_index(drop=True)


def break_even(curve: pd.DataFrame, variant: str = "personal", metric: str = "test/override/mse") -> str | None:
    """The smallest size at which ``variant`` beats the population with its whole interval
    (``diff_high < 0`` for an error, ``diff_low > 0`` for a score such as ``corr``); None if never.

    Examples
    --------
    >>> c = pd.DataFrame({"variant": ["personal"] * 3, "size": ["5", "10", "all"], "diff_low": [-0.1, -0.2, -0.3],
    ...                   "diff_high": [0.2, 0.01, -0.05]})
    >>> break_even(c)
    'all'
    """
    g = curve[curve["variant"] == variant]
    g = g.set_index("size").loc[size_order(g["size"].unique())]
    lower_better = direction(metric) == "lower"
    ok = (g["diff_high"] < 0) if lower_better else (g["diff_low"] > 0)
    hits = [s for s, x in ok.items() if bool(x)]
    return hits[0] if hits else None


def plot_learning_curve(curve: pd.DataFrame, metric: str, path: Path, title: str = "") -> list[Path]:
    """The learning curve (mean and interval over drivers per variant, against the median training
    count of each size) as PNG and SVG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    colors = {"personal": "tab:blue", "population": "tab:gray", "prior": "tab:green"}
    for v in VARIANTS:
        g = curve[(curve["variant"] == v) & curve["mean"].notna() & curve["n_train"].notna()]
        if g.empty:
            continue
        ax.plot(g["n_train"], g["mean"], "o-", color=colors[v], label=v, lw=1.5, ms=4)
        ax.fill_between(g["n_train"], g["low"], g["high"], color=colors[v], alpha=0.2, lw=0)
    ax.set_xscale("log")
    ticks = curve[curve["variant"] == "personal"].dropna(subset=["n_train"])
    ax.set_xticks(ticks["n_train"].tolist())
    ax.set_xticklabels([s if s != "all" else f"all\n({n:.0f})" for s, n in zip(ticks["size"], ticks["n_train"])])
    ax.minorticks_off()
    ax.set_xlabel("the driver's training events n (log scale)")
    ax.set_ylabel(f"{metric}\n(mean over drivers, 95 % interval)")
    ax.set_title(title, fontsize=9)
    ax.legend(frameon=False)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    outs = [path.with_suffix(".png"), path.with_suffix(".svg")]
    for p in outs:
        fig.savefig(p, dpi=150)
    plt.close(fig)
    return outs
