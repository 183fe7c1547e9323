"""The leaderboard's statistics against oracles written from their documentation, and at their bounds.

Each test here was written for mutants of ``copacc/evaluate/statistics.py`` that the other tests let
survive (``make mutants``): the stratified bootstrap recomputed from its documented procedure, the
Wilcoxon test's roundoff-tie and exact-method rules, every option checked at its bound, the results'
immutability.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from copacc.evaluate.statistics import (
    FriedmanResult,
    bootstrap_ci,
    friedman_nemenyi,
    holm,
    nemenyi_q,
    paired_comparison,
)


def _oracle(values: np.ndarray, strata: list[str], n_boot: int, level: float, seed: int) -> tuple[float, float, float]:
    """The documented procedure: per stratum, in sorted label order, ``n_boot`` resamples of as many units
    as it holds from ``default_rng(seed).integers``; the mean over strata; the percentile interval."""
    rng = np.random.default_rng(seed)
    labels = sorted(set(strata))
    s = np.asarray(strata)
    est, boot = 0.0, np.zeros(n_boot)
    for g in labels:
        vg = values[s == g]
        est += vg.mean()
        boot += vg[rng.integers(0, len(vg), size=(n_boot, len(vg)))].mean(axis=1)
    boot /= len(labels)
    low, high = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return est / len(labels), float(low), float(high)


def test_the_bootstrap_is_its_documented_procedure() -> None:
    rng = np.random.default_rng(1)
    v = rng.normal(size=40)
    strata = ["b"] * 15 + ["a"] * 25                      # labels in non-sorted order of appearance
    r = bootstrap_ci(v, strata)                           # the defaults: 2000 resamples, 95 %, seed 0
    est, low, high = _oracle(v, strata, 2000, 0.95, 0)
    assert r.estimate == pytest.approx(est, rel=1e-12) and (r.low, r.high) == pytest.approx((low, high), rel=1e-12)
    r = bootstrap_ci(v, strata, n_boot=500, level=0.8, random_state=4)
    assert (r.low, r.high) == pytest.approx(_oracle(v, strata, 500, 0.8, 4)[1:], rel=1e-12)
    d = paired_comparison(v, np.zeros(40), strata)        # paired: the same procedure on d, same defaults
    assert (d.mean_diff, d.low, d.high) == pytest.approx((est, low, high), rel=1e-12)


def test_resampling_in_blocks_draws_what_one_block_would() -> None:
    """A stratum of more units than a memory block holds is resampled block by block: the same draws."""
    v = np.random.default_rng(2).normal(size=3000)
    r = bootstrap_ci(v, n_boot=2000, random_state=7)
    assert (r.low, r.high) == pytest.approx(_oracle(v, ["x"] * 3000, 2000, 0.95, 7)[1:], rel=1e-12)


def test_options_at_their_bounds() -> None:
    v = [1.0, 2.0, 3.0]
    assert bootstrap_ci(v, n_boot=1).n == 3 and bootstrap_ci(v, level=0.5).level == 0.5
    for bad in ({"n_boot": 0}, {"n_boot": 2.5}, {"level": 0.0}, {"level": 1.0}, {"level": 1.5}):
        with pytest.raises(ValueError):
            bootstrap_ci(v, **bad)
    s = pd.DataFrame({"a": [0.1, 0.2], "b": [0.2, 0.3], "c": [0.3, 0.1]})
    for alpha in (0.0, 1.0, 1.5):
        with pytest.raises(ValueError, match="alpha"):
            friedman_nemenyi(s, "mse", alpha=alpha)
    with pytest.raises(ValueError, match="at least one data set"):
        friedman_nemenyi(s.iloc[:0], "mse")
    with pytest.raises(ValueError, match="at least one data set"):
        friedman_nemenyi(s.iloc[:, :0], "mse")
    assert holm([0.0, 0.5]).tolist() == [0.0, 0.5] and holm([1.0]).tolist() == [1.0]


def test_friedman_at_its_bounds_and_with_the_default_alpha() -> None:
    s = pd.DataFrame({"a": [0.1, 0.2], "b": [0.2, 0.3], "c": [0.3, 0.1]})
    r = friedman_nemenyi(s, "mse")                        # 2 data sets, 3 configurations: enough for the test
    assert np.isfinite(r.statistic) and r.alpha == 0.05 and r.n_datasets == 2
    assert r.cd == pytest.approx(nemenyi_q(3, 0.05) * np.sqrt(3 * 4 / 12.0))
    one = friedman_nemenyi(s.iloc[:1], "mse")
    assert np.isnan(one.statistic) and "at least 2 data sets" in one.note
    two = friedman_nemenyi(s[["a", "b"]], "mse")          # 2 configurations: no Friedman test, a CD all the same
    assert np.isnan(two.statistic) and np.isfinite(two.cd) and "3 configurations" in two.note
    assert "at least 2 configurations" not in two.note
    assert FriedmanResult(r.avg_ranks, r.statistic, r.p_value, r.cd, 2, 3).alpha == 0.05   # the documented level
    lone = friedman_nemenyi(s[["a"]], "mse")
    assert np.isnan(lone.cd) and "at least 2 configurations" in lone.note


def test_the_friedman_test_rejects_only_below_alpha() -> None:
    """p < alpha rejects; p == alpha does not (the note says the groups are descriptive only)."""
    s = pd.DataFrame({"a": [0.1, 0.2, 0.15, 0.3], "b": [0.2, 0.3, 0.25, 0.2], "c": [0.3, 0.4, 0.35, 0.1]})
    p = friedman_nemenyi(s, "mse").p_value
    assert 0.0 < p < 1.0
    assert "does not reject" in friedman_nemenyi(s, "mse", alpha=p).note
    assert "does not reject" not in friedman_nemenyi(s, "mse", alpha=float(np.nextafter(p, 1.0))).note


def test_differences_equal_up_to_roundoff_are_zero_for_the_wilcoxon_test() -> None:
    """d keeps 12 significant digits of the compared values: 0.1 + 0.2 against 0.3 is no difference."""
    a = np.array([0.1 + 0.2] * 6 + [1.0, 2.0])
    b = np.array([0.3] * 6 + [0.5, 0.5])
    r = paired_comparison(a, b)
    assert r.n_nonzero == 2
    z = paired_comparison(np.zeros(5), np.zeros(5))        # scale 0: nothing to round, nothing differs
    assert (z.p_value, z.n_nonzero) == (1.0, 0)
    small = paired_comparison(np.array([0.1 + 0.2] * 6 + [0.5, 0.9]), np.array([0.3] * 6 + [0.1, 0.2]))
    assert small.n_nonzero == 2                            # below a scale of 1 too
    # at scale 100, d keeps 12 - 1 - 2 = 9 decimals: 3e-10 apart is a tie (the asymptotic method, not the
    # exact one), 2e-9 apart is not
    base = np.arange(1.0, 9.0)
    for offset, tied in ((3e-10, True), (2e-9, False)):
        a = 100.0 + base * 1e-3
        a[1] = 100.0 + base[0] * 1e-3 + offset
        r = paired_comparison(a, np.full(8, 100.0))
        d = np.round(a - 100.0, 9)
        assert (np.unique(np.abs(d)).size < d.size) == tied
        want = stats.wilcoxon(d, zero_method="wilcox", correction=False,
                              method="asymptotic" if tied else "exact").pvalue
        assert r.p_value == pytest.approx(want, rel=1e-12) and r.n_nonzero == 8, offset


def test_the_exact_wilcoxon_distribution_up_to_50_differences() -> None:
    rng = np.random.default_rng(3)
    for n, method in ((50, "exact"), (51, "asymptotic")):
        d = rng.permutation(np.arange(1, n + 1)) * np.where(rng.random(n) < 0.4, -1.0, 1.0)   # no ties
        r = paired_comparison(d, np.zeros(n))
        want = stats.wilcoxon(d, zero_method="wilcox", correction=False, method=method).pvalue
        assert r.p_value == pytest.approx(want, rel=1e-12), n


def test_results_cannot_be_changed_after_the_fact() -> None:
    s = pd.DataFrame({"a": [0.1, 0.2], "b": [0.2, 0.3], "c": [0.3, 0.1]})
    for res in (bootstrap_ci([1.0, 2.0]), paired_comparison([1.0, 2.0], [0.0, 1.0]), friedman_nemenyi(s, "mse")):
        with pytest.raises(dataclasses.FrozenInstanceError):
            res.n = 0
