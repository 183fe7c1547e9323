"""Leaderboard statistics against known answers: hand computations, exact distributions, Demšar's table."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from copacc.evaluate.statistics import (
    HIGHER_IS_BETTER,
    _cliques,
    bootstrap_ci,
    direction,
    friedman_nemenyi,
    holm,
    nemenyi_q,
    paired_comparison,
    plot_critical_difference,
    ranks,
)


# ------------------------------------------------------------------------------------- direction
@pytest.mark.parametrize("metric, expected", [
    ("test/override/corr", "higher"), ("pearson", "higher"), ("test/all/accuracy", "higher"),
    ("test/all/f1_macro", "higher"), ("test/all/precision_macro", "higher"), ("test/all/recall_macro", "higher"),
    ("train/all/ari", "higher"), ("test/all/ari_intent", "higher"), ("cv/train/accuracy", "higher"),
    ("test/all/F1_weighted", "higher"),
    ("test/override/mse", "lower"), ("test/all/mae", "lower"), ("test/override/dtw", "lower"),
    ("test/override/peak_accel_err", "lower"), ("test/override/velocity_gained_err", "lower"),
    ("test/override/max_jerk_err", "lower"), ("test/override/centroid_mse", "lower"), ("val/loss", "lower"),
    ("train/huber_loss", "lower"), ("accuracy_err", "lower"),
    ("pearson/mse", "lower"),          # only the last path element counts
])
def test_direction_table(metric: str, expected: str) -> None:
    assert direction(metric) == expected


def test_direction_names_exported_and_empty_refused() -> None:
    assert {"corr", "pearson", "accuracy", "f1", "precision", "recall", "ari"} <= set(HIGHER_IS_BETTER)
    with pytest.raises(ValueError, match="last path element"):
        direction("test/all/")


# ------------------------------------------------------------------------------------- bootstrap
def test_bootstrap_constant_values_degenerate_interval() -> None:
    r = bootstrap_ci(np.full(57, 0.7), strata=np.repeat(["a", "b", "c"], 19))
    assert r.low == r.high == r.estimate
    assert r.estimate == pytest.approx(0.7)
    assert (r.n, r.level) == (57, 0.95)


def test_bootstrap_normal_sample_half_width() -> None:
    n = 2000
    x = np.random.default_rng(12345).normal(0.0, 1.0, n)
    r = bootstrap_ci(x)
    assert r.estimate == pytest.approx(x.mean(), abs=1e-12)
    assert r.low < x.mean() < r.high
    half, expected = (r.high - r.low) / 2, 1.96 / math.sqrt(n)
    assert abs(half - expected) < 0.10 * expected


def test_bootstrap_strata_weigh_equally() -> None:
    rng = np.random.default_rng(3)
    small, large = rng.normal(size=10), rng.normal(size=1000)
    values = np.concatenate([small - small.mean(), large - large.mean() + 10.0])   # stratum means 0 and 10
    strata = ["small"] * 10 + ["large"] * 1000
    r = bootstrap_ci(values, strata)
    assert r.estimate == pytest.approx(5.0, abs=1e-9)                    # not the pooled 9.9
    assert r.low < 5.0 < r.high


def test_bootstrap_resamples_within_strata() -> None:
    # each stratum constant and keeping its size in every resample: the statistic cannot move.
    # A pooled resample would vary the share of the two strata, and the interval would not be a point.
    values = np.r_[np.zeros(10), np.full(1000, 10.0)]
    r = bootstrap_ci(values, np.r_[np.zeros(10), np.ones(1000)])
    assert (r.estimate, r.low, r.high) == (5.0, 5.0, 5.0)


def test_bootstrap_stratified_standard_error() -> None:
    # SE of (m_A + m_B) / 2 = 0.5 sqrt(1/500 + 9/2000) = 0.0403 for n_A = 500, sd 1 and n_B = 2000, sd 3
    rng = np.random.default_rng(7)
    a, b = rng.normal(0, 1, 500), rng.normal(0, 3, 2000)
    r = bootstrap_ci(np.r_[a, b], ["A"] * 500 + ["B"] * 2000)
    expected = 1.96 * 0.5 * math.sqrt(a.var(ddof=1) / 500 + b.var(ddof=1) / 2000)
    assert abs((r.high - r.low) / 2 - expected) < 0.10 * expected


def test_bootstrap_deterministic_by_seed() -> None:
    x = np.random.default_rng(0).exponential(size=300)
    strata = np.arange(300) % 4
    assert bootstrap_ci(x, strata, random_state=5) == bootstrap_ci(x, strata, random_state=5)
    other = bootstrap_ci(x, strata, random_state=6)
    assert (other.low, other.high) != (bootstrap_ci(x, strata, random_state=5).low,
                                       bootstrap_ci(x, strata, random_state=5).high)
    assert other.estimate == bootstrap_ci(x, strata, random_state=5).estimate


def test_bootstrap_refuses_nan_empty_and_misaligned_strata() -> None:
    with pytest.raises(ValueError, match="2 NaN"):
        bootstrap_ci([1.0, np.nan, 2.0, np.nan])
    with pytest.raises(ValueError, match="empty"):
        bootstrap_ci([])
    with pytest.raises(ValueError, match="3 labels for 4 values"):
        bootstrap_ci([1.0, 2.0, 3.0, 4.0], strata=["a", "a", "b"])
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci([1.0, 2.0], level=95)


# ---------------------------------------------------------------------------------------- paired
def test_paired_constant_shift() -> None:
    a = np.random.default_rng(1).normal(size=30)
    r = paired_comparison(a, a + 1.0)
    assert r.mean_diff == pytest.approx(-1.0)
    assert r.low == pytest.approx(-1.0) and r.high == pytest.approx(-1.0)
    assert r.p_value < 1e-3
    assert (r.n, r.n_nonzero) == (30, 30)


def test_paired_identical_samples() -> None:
    a = np.random.default_rng(2).normal(size=25)
    r = paired_comparison(a, a.copy())
    assert (r.mean_diff, r.low, r.high) == (0.0, 0.0, 0.0)
    assert r.p_value == 1.0 and r.n_nonzero == 0


def test_paired_symmetric_zero_mean_difference() -> None:
    rng = np.random.default_rng(4)
    a = rng.normal(size=40)
    d = rng.permutation(np.r_[np.ones(20), -np.ones(20)])
    r = paired_comparison(a, a - d)
    assert r.p_value > 0.5
    assert r.mean_diff == pytest.approx(0.0, abs=1e-12)
    assert r.low < 0 < r.high


def test_paired_exact_wilcoxon_known_values() -> None:
    # d = 1..10, all positive: T- = 0, exact two-sided p = 2 / 2^10
    d = np.arange(1.0, 11.0)
    assert paired_comparison(d, np.zeros(10)).p_value == pytest.approx(2 / 1024, rel=1e-12)
    # d = 1..9 and -10: T- = 10; 43 of the 2^10 sign patterns have T- <= 10 -> p = 2 * 43 / 1024
    d2 = np.r_[np.arange(1.0, 10.0), -10.0]
    assert paired_comparison(d2, np.zeros(10)).p_value == pytest.approx(86 / 1024, rel=1e-12)


def test_paired_zero_differences_are_dropped() -> None:
    # zero_method="wilcox": three zeros added to d = 1..10 change neither the test nor its exactness
    d = np.r_[0.0, 0.0, 0.0, np.arange(1.0, 11.0)]
    r = paired_comparison(d, np.zeros(13))
    assert (r.n, r.n_nonzero) == (13, 10)
    assert r.p_value == pytest.approx(2 / 1024, rel=1e-12)


def test_paired_roundoff_ties() -> None:
    # a - (a + 0.3) is -0.3 only up to roundoff; the test must see 20 tied ranks, as for d = -1 exactly
    a = np.linspace(0.1, 2.0, 20)
    r = paired_comparison(a, a + 0.3)
    assert r.p_value == pytest.approx(paired_comparison(np.zeros(20), np.ones(20)).p_value, rel=1e-12)
    # asymptotic with tie correction: T = 0, mean 105, var = 20*21*41/24 - (20^3 - 20)/48 = 551.25
    assert r.p_value == pytest.approx(math.erfc(105 / math.sqrt(551.25) / math.sqrt(2)), rel=1e-9)


def test_paired_roundoff_residues_are_zeros() -> None:
    a = np.random.default_rng(5).uniform(1.0, 100.0, 200)
    b = (a * 0.1) / 0.1                                     # the same values, some one ulp away
    assert (a != b).any()
    r = paired_comparison(a, b)
    assert r.p_value == 1.0 and r.n_nonzero == 0


def test_paired_interval_is_stratified() -> None:
    a = np.r_[np.full(10, 1.0), np.full(1000, 3.0)]
    r = paired_comparison(a, np.zeros(1010), strata=[0] * 10 + [1] * 1000)
    assert (r.mean_diff, r.low, r.high) == (2.0, 2.0, 2.0)


def test_paired_refuses_mismatch_and_nan() -> None:
    with pytest.raises(ValueError, match=r"len\(a\) = 3, len\(b\) = 4"):
        paired_comparison([1.0, 2.0, 3.0], [1.0, 2.0, 3.0, 4.0])
    with pytest.raises(ValueError, match="b has 1 NaN"):
        paired_comparison([1.0, 2.0, 3.0], [1.0, np.nan, 3.0])


# ------------------------------------------------------------------------------------------ holm
def test_holm_hand_computed() -> None:
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1 = 0.02, 0.03, 0.06, 0.04 -> running max 0.06
    np.testing.assert_allclose(holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02], rtol=1e-12)


def test_holm_monotone_and_capped() -> None:
    # sorted 0.01, 0.4, 0.45, 0.7 times 4, 3, 2, 1 = 0.04, 1.2, 0.9, 0.7 -> capped 1, then monotone 1, 1
    np.testing.assert_allclose(holm([0.45, 0.01, 0.7, 0.4]), [1.0, 0.04, 1.0, 1.0], rtol=1e-12)
    # monotonicity alone: 0.03, 0.04, 0.03 -> 0.03, 0.04, 0.04
    np.testing.assert_allclose(holm([0.01, 0.02, 0.03]), [0.03, 0.04, 0.04], rtol=1e-12)


def test_holm_nan_passthrough() -> None:
    out = holm([0.01, np.nan, 0.04, 0.03, 0.005])           # m = 4, not 5
    assert np.isnan(out[1])
    np.testing.assert_allclose(out[[0, 2, 3, 4]], [0.03, 0.06, 0.06, 0.02], rtol=1e-12)
    assert holm([]).shape == (0,)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        holm([0.5, 1.5])


# ----------------------------------------------------------------------------------------- ranks
def test_ranks_by_direction_ties_and_nan() -> None:
    m = {"a": 0.3, "b": 0.1, "c": 0.2}
    assert ranks(m, "test/override/mse") == {"a": 3.0, "b": 1.0, "c": 2.0}
    assert ranks(m, "test/override/pearson") == {"a": 1.0, "b": 3.0, "c": 2.0}
    assert ranks({"a": 1.0, "b": 1.0, "c": 0.0}, "mse") == {"a": 2.5, "b": 2.5, "c": 1.0}
    assert ranks({"a": np.nan, "b": 0.5, "c": np.nan, "d": 0.2}, "test/all/accuracy") == \
        {"a": 3.5, "b": 1.0, "c": 3.5, "d": 2.0}
    assert ranks({"a": np.inf, "b": np.nan}, "mse") == {"a": 1.0, "b": 2.0}     # NaN after even inf


# -------------------------------------------------------------------------------------- friedman
DEMSAR_Q05 = [1.960, 2.343, 2.569, 2.728, 2.850, 2.949, 3.031, 3.102, 3.164]     # Demšar (2006), Table 5(a)


@pytest.mark.parametrize("k, q", list(zip(range(2, 11), DEMSAR_Q05)))
def test_nemenyi_q_matches_demsar_table(k: int, q: float) -> None:
    # the table divides q values printed to 3 decimals by sqrt(2), hence up to 7e-4 off the exact quantile
    assert nemenyi_q(k, 0.05) == pytest.approx(q, abs=1e-3)


def test_friedman_hand_computed() -> None:
    s = pd.DataFrame({"a": [0.1, 0.2, 0.1, 0.3], "b": [0.2, 0.3, 0.3, 0.4], "c": [0.3, 0.4, 0.2, 0.5]})
    r = friedman_nemenyi(s, "test/override/mse")
    # row ranks (1,2,3), (1,2,3), (1,3,2), (1,2,3): R = 1, 2.25, 2.75;
    # chi2 = 12 N / (k (k+1)) * sum R^2 - 3 N (k+1) = 4 * 14.625 - 48 = 6.5; chi2(2 df) sf = exp(-6.5 / 2)
    assert r.avg_ranks.to_dict() == {"a": 1.0, "b": 2.25, "c": 2.75}
    assert r.statistic == pytest.approx(6.5)
    assert r.p_value == pytest.approx(math.exp(-3.25))
    assert (r.n_datasets, r.n_configs, r.note) == (4, 3, "")


def test_friedman_higher_is_better_reverses_ranks() -> None:
    s = pd.DataFrame({"a": [0.1, 0.2, 0.1, 0.3], "b": [0.2, 0.3, 0.3, 0.4], "c": [0.3, 0.4, 0.2, 0.5]})
    r = friedman_nemenyi(s, "test/override/pearson")
    assert r.avg_ranks.to_dict() == {"c": 1.25, "b": 1.75, "a": 3.0}
    assert list(r.avg_ranks.index) == ["c", "b", "a"]                  # best first
    assert r.statistic == pytest.approx(6.5)                           # chi2 does not depend on the direction


def test_friedman_one_configuration_best_everywhere() -> None:
    rng = np.random.default_rng(0)
    s = pd.DataFrame(rng.uniform(0.5, 1.0, (12, 4)), columns=["gpr", "gmr", "mlp", "knn"])
    s.insert(2, "hybrid", s.min(axis=1) - 0.1)
    r = friedman_nemenyi(s, "test/override/mse")
    assert r.avg_ranks.index[0] == "hybrid" and r.avg_ranks["hybrid"] == 1.0
    assert r.p_value < 0.01
    assert r.n_configs == 5 and r.n_datasets == 12


def test_friedman_ties_share_average_rank() -> None:
    s = pd.DataFrame({"a": [0.1, 0.1], "b": [0.1, 0.2], "c": [0.3, 0.3]})
    r = friedman_nemenyi(s, "mse")
    assert r.avg_ranks.to_dict() == {"a": 1.25, "b": 1.75, "c": 3.0}


def test_critical_difference_hand_computed() -> None:
    # Demšar's example: k = 4 algorithms, N = 14 data sets: CD = 2.569 sqrt(4*5 / (6*14)) = 1.25
    s = pd.DataFrame(np.random.default_rng(1).normal(size=(14, 4)), columns=list("abcd"))
    r = friedman_nemenyi(s, "mse")
    assert r.cd == pytest.approx(nemenyi_q(4) * math.sqrt(20 / 84), rel=1e-12)
    assert r.cd == pytest.approx(1.25, abs=0.005)
    assert friedman_nemenyi(s, "mse", alpha=0.10).cd < r.cd


def test_friedman_undefined_cases_say_why() -> None:
    two = pd.DataFrame({"a": [0.1, 0.2, 0.3], "b": [0.2, 0.1, 0.4]})
    r = friedman_nemenyi(two, "mse")
    assert math.isnan(r.statistic) and math.isnan(r.p_value)
    assert "3 configurations" in r.note
    assert r.cd == pytest.approx(1.959964 * math.sqrt(6 / 18), rel=1e-6)     # k = 2: q = z_0.975
    one = friedman_nemenyi(pd.DataFrame({"a": [0.1], "b": [0.2], "c": [0.3]}), "mse")
    assert math.isnan(one.statistic) and "2 data sets" in one.note
    flat = friedman_nemenyi(pd.DataFrame(np.ones((3, 3)), columns=list("abc")), "mse")
    assert math.isnan(flat.statistic) and "tie" in flat.note


def test_friedman_not_rejecting_is_noted_and_nan_refused() -> None:
    s = pd.DataFrame({"a": [1, 2, 3, 1], "b": [2, 3, 1, 2], "c": [3, 1, 2, 3]}, dtype=float)
    assert "does not reject" in friedman_nemenyi(s, "mse").note
    s.iloc[1, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        friedman_nemenyi(s, "mse")


# --------------------------------------------------------------------------------------- diagram
def test_cliques_differ_by_less_than_cd() -> None:
    assert _cliques(np.array([1.0, 1.5, 2.8, 3.0, 4.5]), 1.6) == [(0, 1), (1, 3), (3, 4)]
    assert _cliques(np.array([1.0, 2.0]), 1.0) == []                    # a difference of CD is significant
    assert _cliques(np.array([1.0, 2.0, 3.0]), 5.0) == [(0, 2)]


@pytest.mark.parametrize("k", [1, 2, 7])
def test_plot_critical_difference_writes_png_and_svg(tmp_path, k: int) -> None:
    s = pd.DataFrame(np.random.default_rng(k).normal(size=(10, k)), columns=[f"config_{i}" for i in range(k)])
    paths = plot_critical_difference(friedman_nemenyi(s, "test/override/mse"), tmp_path / "cd" / "mse.png",
                                     title="test/override/mse")
    assert paths == [tmp_path / "cd" / "mse.png", tmp_path / "cd" / "mse.svg"]
    png, svg = paths
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 1000
    assert "<svg" in svg.read_text()
