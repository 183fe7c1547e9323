"""The crossover summary (copacc.run.crossover): known answers on constructed per-event tables."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from copacc.report.crossover import verdicts
from copacc.run.crossover import level_of, summarise, wasserstein_interval


def _events(n: int = 60, seed: int = 0) -> pd.DataFrame:
    """Two data sets per level; a hybrid that keeps the true peaks (small error) and a regressor that
    halves their spread around the mean (larger error): regression to the mean, by construction."""
    rng = np.random.default_rng(seed)
    rows = []
    for level in (0.0, 0.6):
        for stratum in ("ds0", "ds1"):
            true = rng.uniform(0.5, 2.5, n)
            for config, pred, err in (("hyb", true + 0.02 * rng.standard_normal(n), 0.05),
                                      ("reg", true.mean() + 0.5 * (true - true.mean()), 0.20)):
                rows.append(pd.DataFrame({"level": level, "config": config, "stratum": stratum, "trip": "t",
                                          "event": np.arange(n), "mse": err + 0.01 * rng.random(n),
                                          "peak_accel_err": np.abs(pred - true), "peak_true": true, "peak_pred": pred}))
    return pd.concat(rows, ignore_index=True)


def test_summary_estimates_intervals_and_regression_to_the_mean() -> None:
    ev = _events()
    est, cmp = summarise(ev, hybrids=("hyb",), regressors=("reg",), n_boot=200)
    assert len(est) == 4 and set(est["n_events"]) == {120} and set(est["n_datasets"]) == {2}
    e = est.set_index(["level", "config"])
    for key, g in ev.groupby(["level", "config"]):
        assert e.loc[key, "mse"] == pytest.approx(g.groupby("stratum")["mse"].mean().mean())
        assert e.loc[key, "mse low"] < e.loc[key, "mse"] < e.loc[key, "mse high"]
    assert e.loc[(0.0, "reg"), "spread_ratio"] == pytest.approx(0.5)             # halved spread
    assert e.loc[(0.0, "hyb"), "spread_ratio"] == pytest.approx(1.0, abs=0.02)
    assert e.loc[(0.0, "hyb"), "w1_peak"] < 0.05 < 0.2 < e.loc[(0.0, "reg"), "w1_peak"]
    c = cmp.set_index(["level", "metric"])
    assert set(cmp["verdict"]) == {"hybrid better"}
    assert c.loc[(0.0, "mse"), "diff"] == pytest.approx(-0.15, abs=0.01) and c.loc[(0.0, "mse"), "p_holm"] < 1e-6
    assert c.loc[(0.6, "w1_peak"), "diff high"] < 0                               # paired bootstrap excludes 0
    assert verdicts(cmp, ("mse",)) == ["latent sd 0, mse: hyb beats every regressor",
                                       "latent sd 0.6, mse: hyb beats every regressor"]


def test_a_tie_and_a_loss_are_called_so() -> None:
    ev = _events()
    reg = ev["config"] == "reg"
    ev.loc[reg, "mse"] = ev.loc[ev["config"] == "hyb", "mse"].to_numpy()[::-1]    # same values, other events
    ev.loc[reg, "peak_accel_err"] = 0.0                                           # regressor exact on peaks
    _, cmp = summarise(ev, hybrids=("hyb",), regressors=("reg",), n_boot=200)
    c = cmp.set_index(["level", "metric"])
    assert c.loc[(0.0, "peak_accel_err"), "verdict"] == "regressor better"
    assert c.loc[(0.0, "mse"), "p_holm"] > 0.05 and c.loc[(0.0, "mse"), "verdict"] == "tie"
    assert verdicts(cmp, ("peak_accel_err", "mse"))[:3] == [
        "latent sd 0, peak_accel_err: no hybrid beats every regressor; significantly worse: hyb > reg",
        "latent sd 0.6, peak_accel_err: no hybrid beats every regressor; significantly worse: hyb > reg",
        "latent sd 0, mse: no hybrid beats every regressor; every pair ties"]


def test_wasserstein_interval_is_paired_on_the_same_events() -> None:
    ev = _events()
    a = ev[(ev["level"] == 0.0) & (ev["config"] == "hyb")]
    b = ev[(ev["level"] == 0.0) & (ev["config"] == "reg")]
    d, lo, hi = wasserstein_interval(a, b, n_boot=100)
    w_a, w_b = wasserstein_interval(a, n_boot=10)[0], wasserstein_interval(b, n_boot=10)[0]
    assert d == pytest.approx(w_a - w_b) and lo <= d <= hi
    with pytest.raises(ValueError, match="not tested on the same events"):
        wasserstein_interval(a, b.iloc[1:], n_boot=10)


def test_level_of_reads_the_override_or_the_twin_default() -> None:
    assert level_of("seed=1 twin.driver.intent_latent_sd=0.45 experiment=paper") == 0.45
    assert level_of("experiment=paper seed=0") == 0.15                           # DriverConfig's default
    assert level_of("xtwin.driver.intent_latent_sd=9") == 0.15                   # not the key
