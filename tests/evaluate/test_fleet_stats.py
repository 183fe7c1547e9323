"""Fleet statistics (copacc.evaluate.fleet): per-driver splits, the partial-pooling prior, the curve
and its break-even, on data whose answers are known."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from copacc.evaluate.fleet import (
    ShrinkagePrior,
    break_even,
    driver_folds,
    learning_curve,
    shrinkage_prior,
    size_order,
    split_driver,
    subset_metrics,
)


def test_a_driver_split_is_a_stratified_partition_in_a_seeded_order() -> None:
    rows = np.arange(100, 140)
    mode = np.array(["manual"] * 30 + ["override"] * 10)
    s = split_driver("d0", rows, mode, 0.3, seed=7)
    assert sorted(np.concatenate([s.train, s.test]).tolist()) == rows.tolist()     # nothing lost or doubled
    assert not set(s.train) & set(s.test)
    test_modes = mode[s.test - 100]
    assert (test_modes == "manual").sum() == 9 and (test_modes == "override").sum() == 3
    again = split_driver("d0", rows, mode, 0.3, seed=7)
    assert np.array_equal(again.train, s.train) and np.array_equal(again.test, s.test)
    other = split_driver("d0", rows, mode, 0.3, seed=8)
    assert not np.array_equal(other.train, s.train)


def test_driver_folds_are_balanced_and_need_enough_drivers() -> None:
    f = driver_folds([f"d{i}" for i in range(11)], 5, seed=0)
    assert sorted(np.bincount(list(f.values())).tolist()) == [2, 2, 2, 2, 3]
    with pytest.raises(ValueError, match="population_folds"):
        driver_folds(["a", "b"], 5, seed=0)


def test_the_prior_recovers_known_within_and_between_driver_variances() -> None:
    rng = np.random.default_rng(0)
    L, sigma, tau = 4, 0.5, 0.2
    offsets = rng.normal(0.0, tau, (400, L))                      # 400 drivers, true offsets N(0, tau²)
    R = {f"d{i}": offsets[i] + rng.normal(0.0, sigma, (rng.integers(5, 40), L)) for i in range(400)}
    p = shrinkage_prior(R)
    np.testing.assert_allclose(p.sigma2, sigma ** 2, rtol=0.05)
    np.testing.assert_allclose(p.tau2, tau ** 2, rtol=0.25)
    w = [p.weight(n).mean() for n in (1, 5, 20, 100)]
    assert all(a < b for a, b in zip(w, w[1:])) and 0 < w[0] and w[-1] < 1      # more events, less shrinkage
    # a driver's offset from n events: the weight times their mean residual
    r = R["d0"]
    np.testing.assert_allclose(p.offset(r), p.weight(len(r)) * r.mean(axis=0))
    assert np.array_equal(p.offset(np.zeros((0, L))), np.zeros(L))


def test_no_between_driver_spread_means_full_shrinkage() -> None:
    rng = np.random.default_rng(1)
    R = {f"d{i}": rng.normal(0.0, 1.0, (20, 3)) for i in range(300)}      # every driver the same
    p = shrinkage_prior(R)
    assert p.weight(20).max() < 0.2
    zero = ShrinkagePrior(sigma2=np.ones(3), tau2=np.zeros(3))
    assert np.array_equal(zero.weight(50), np.zeros(3))
    with pytest.raises(ValueError, match="at least 2 drivers"):
        shrinkage_prior({"a": np.ones((5, 3))})


def test_subset_metrics_use_the_training_runs_names_and_subsets() -> None:
    A = np.zeros((3, 10))
    A_hat = np.zeros((3, 10))
    A_hat[0] += 1.0                                             # one override event 1 m/s² off
    m = subset_metrics(A, A_hat, np.full(3, 10.0), np.array(["override", "manual", "manual"]))
    assert m["test/override/mse"] == 1.0 and m["test/manual/mse"] == 0.0
    assert m["test/all/mse"] == pytest.approx(1 / 3) and m["test/override/n_events"] == 1.0


def _rows(pers: dict[str, list[float]], pop: list[float]) -> pd.DataFrame:
    out = []
    for i, p in enumerate(pop):
        out.append({"driver": f"d{i}", "variant": "population", "size": "-", "n_train": 0, "m": p})
        for size, vals in pers.items():
            out.append({"driver": f"d{i}", "variant": "personal", "size": size, "n_train": 50 if size == "all" else int(size),
                        "m": vals[i]})
    return pd.DataFrame(out)


def test_curve_and_break_even_on_known_differences() -> None:
    pop = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    rows = _rows({"5": [x + 0.5 for x in pop], "10": [x - 0.1 + 0.3 * (i % 2) for i, x in enumerate(pop)],
                  "all": [x - 0.4 for x in pop]}, pop)
    c = learning_curve(rows, "m", n_boot=500)
    per = c[c["variant"] == "personal"].set_index("size")
    assert per.loc["5", "diff"] == pytest.approx(0.5) and per.loc["5", "diff_low"] == pytest.approx(0.5)
    assert per.loc["all", "diff_high"] == pytest.approx(-0.4)
    assert per.loc["10", "diff_low"] < 0 < per.loc["10", "diff_high"]           # mixed signs: not yet
    assert list(per.index) == ["5", "10", "all"] and per.loc["all", "n_train"] == 50
    popc = c[c["variant"] == "population"]
    assert popc["mean"].tolist() == [3.5, 3.5, 3.5]
    assert break_even(c, "personal", "test/override/mse") == "all"
    assert break_even(c, "personal", "test/override/corr") == "5"        # a score: higher is better
    assert size_order(["all", "40", "5", "10"]) == ["5", "10", "40", "all"]


def test_failed_fits_leave_their_drivers_out_of_that_size_only() -> None:
    pop = [1.0, 2.0, 3.0]
    rows = _rows({"5": [np.nan, np.nan, 2.0], "all": [0.5, 1.5, 2.5]}, pop)
    c = learning_curve(rows, "m", n_boot=200).set_index(["variant", "size"])
    assert c.loc[("personal", "5"), "n_drivers"] == 1 and np.isnan(c.loc[("personal", "5"), "mean"])
    assert c.loc[("personal", "all"), "n_drivers"] == 3
