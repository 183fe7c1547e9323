"""benchmarks/bench_fleet.py: its functions on small synthetic fleets and (slow) its ``--quick`` run —
the table's columns, row counts and invariants (exponents finite, ARI in [-1, 1]); never timings."""

from __future__ import annotations

import argparse
import math

import numpy as np
import pytest

from tests.helpers import benchmark_module, families

FIT_STAGES = ["cluster ward", "cluster minibatch_ward", "k_selection exact", "k_selection", "hybrid fit"]


@pytest.fixture(scope="module")
def bf():
    with benchmark_module("bench_fleet") as module:
        yield module


def args(**kw) -> argparse.Namespace:
    base = {"k": 3, "seed": 0, "n_leaves": 40, "ward_max_gb": 1.0, "kselect_max": 1e9, "kselect_sample": 100,
            "threads": 1}
    return argparse.Namespace(**{**base, **kw})


def fleet(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """n events: three profile families (tests.helpers) and 11 contexts that carry the family."""
    A, fam = families(n=n // 3, seed=seed)
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(len(A), 11)) + fam[:, None]
    return X, A


def check_rows(bf, rows: list[dict], complete: bool = False) -> None:
    """The invariants every table of the benchmark holds (``complete``: every column present, as main returns)."""
    for r in rows:
        if complete:
            assert list(r) == list(bf.COLUMNS), r
        r = {k: r.get(k) for k in bf.COLUMNS}
        assert r["stage"] in bf.STAGES and r["data"] in ("simulated", "resampled") and r["n_events"] > 0
        assert r["backend"] in ("serial", "dask")
        ran = r["wall_s"] is not None
        assert ran == (r["peak_rss_mb"] is not None) or str(r["note"]).startswith("failed"), r
        assert ran or str(r["note"]).startswith(("skipped: ", "failed: ")), r
        if ran:
            assert r["wall_s"] >= 0 and r["peak_rss_mb"] > 0
        if r["ari_vs_ward"] is not None:
            assert r["stage"] == "cluster minibatch_ward" and -1.0 <= r["ari_vs_ward"] <= 1.0
            assert r["ess_vs_ward"] > 0
        if r["exponent"] is not None:
            assert math.isfinite(r["exponent"])


def test_growth_exponent_is_the_log_log_slope(bf) -> None:
    n = [1e3, 1e4, 1e5]
    assert bf.growth_exponent(n, [2e-3 * x**2 for x in n]) == pytest.approx(2.0)
    assert bf.growth_exponent(n, [5.0, 5.0, 5.0]) == pytest.approx(0.0, abs=1e-12)
    assert math.isnan(bf.growth_exponent([1e3], [1.0])) and math.isnan(bf.growth_exponent([10, 10], [1, 2]))


@pytest.mark.parametrize(("n", "scale", "drivers"), [(1000, 1.0, 5), (10_000, 1.0, 45), (40, 0.2, 1), (100_000, 1.0, 449)])
def test_twin_config_reaches_about_the_size(bf, n: int, scale: float, drivers: int) -> None:
    cfg = bf.twin_config(n, scale)
    total = cfg.n_drivers * sum(t.n_events for t in cfg.trips.values())
    assert cfg.n_drivers == drivers and abs(total - n) <= 0.02 * n + 2
    assert [t.type for t in cfg.trips.values()] == ["forced_acc", "manual", "shared"]
    assert cfg.logger.formats == ["parquet"] and not cfg.logger.write_truth_state


def test_resample_draws_jittered_events_of_the_pool(bf) -> None:
    X, A = fleet(90)
    Xr, Ar = bf.resample(X, A, 500, seed=1)
    assert Xr.shape == (500, 11) and Ar.shape == (500, A.shape[1])
    # every resampled profile is a pool profile plus ~0.02 m/s² of noise per point
    d = np.sqrt(((Ar[:, None, :] - A[None]) ** 2).mean(axis=2)).min(axis=1)
    assert 0.01 < d.mean() < 0.03
    np.testing.assert_array_equal(bf.resample(X, A, 500, seed=1)[1], Ar)


def test_fit_stages_rows_and_exponents(bf) -> None:
    rows: list[dict] = []
    for n in (150, 300):
        X, A = fleet(n, seed=n)
        bf.fit_stages(X, A, "resampled", args(), rows)
    assert [r["stage"] for r in rows] == FIT_STAGES * 2 and [r["n_events"] for r in rows] == [150] * 5 + [300] * 5
    bf.add_exponents(rows)
    check_rows(bf, rows)
    assert all(r["wall_s"] is not None and r["exponent"] is not None for r in rows), rows
    mbw = [r for r in rows if r["stage"] == "cluster minibatch_ward"]
    assert mbw[0]["note"] == "40 leaves" and mbw[1]["ari_vs_ward"] == 1.0   # well-separated families
    exact = [r["note"] for r in rows if r["stage"] == "k_selection exact"]
    assert exact == ["silhouette_stability K = 2"] * 2                     # the rule's plateau (module docstring)
    sampled = [r["note"] for r in rows if r["stage"] == "k_selection"]
    assert sampled[0].startswith("silhouette_stability K = 2, silhouettes on 100 sampled events (exact K = 2, ")
    gaps = [float(n.rsplit("= ", 1)[1].rstrip(")")) for n in sampled]
    assert all(0 < g < 0.1 for g in gaps), sampled                        # a sample, near the exact curve
    assert rows[4]["note"].startswith("clustering ")                       # the hybrid's own timings


def test_stages_over_their_limits_are_skipped_with_the_reason(bf) -> None:
    rows: list[dict] = []
    X, A = fleet(150)
    bf.fit_stages(X, A, "resampled", args(ward_max_gb=1e-6, kselect_max=100, n_leaves=None), rows)
    check_rows(bf, rows)
    by = {r["stage"]: r for r in rows}
    assert by["cluster ward"]["note"].startswith("skipped: condensed distance matrix 8.94e-05 GB > --ward-max-gb")
    assert by["k_selection exact"]["note"] == "skipped: silhouette is O(N²) time; N > --kselect-max 100"
    assert by["k_selection"]["note"] == "silhouette_stability K = 2, silhouettes on 100 sampled events"
    rows = []
    bf.fit_stages(X, A, "resampled", args(kselect_sample=1000), rows)
    assert {r["stage"]: r for r in rows}["k_selection"]["note"].startswith(
        "silhouette_stability K = 2, silhouettes on all events (N <= --kselect-sample: exact) (exact K = 2, "
        "max |Δ silhouette| = 0.000)")
    assert by["cluster minibatch_ward"].get("ari_vs_ward") is None
    assert by["cluster minibatch_ward"]["note"] == "150 leaves (N <= n_leaves: plain Ward)"   # the config's 1000


def test_a_failing_stage_is_recorded_and_the_run_goes_on(bf) -> None:
    rows: list[dict] = []
    with bf.measured(rows, "hybrid fit", "serial", "simulated", 9):
        raise ValueError("cluster(s) [0] have fewer than 2 members")
    (r,) = rows
    assert r["wall_s"] is None and r["note"] == "failed: ValueError: cluster(s) [0] have fewer than 2 members"
    bf.add_exponents(rows)
    assert r["exponent"] is None


def test_end_to_end_is_the_largest_fleet_with_a_hybrid_fit(bf) -> None:
    def row(stage, backend, n, wall, fleet):
        return {"stage": stage, "backend": backend, "data": "simulated", "n_events": n, "wall_s": wall, "fleet": fleet}
    rows = [row("simulate", "serial", 1000, 10.0, 1000), row("simulate", "dask", 1000, 8.0, 1000),
            row("build", "serial", 1000, 4.0, 1000), row("build", "dask", 1000, 5.0, 1000),
            row("k_selection", "serial", 990, 3.0, 1000), row("hybrid fit", "serial", 990, 2.0, 1000),
            row("simulate", "dask", 10_000, 50.0, 10_000), row("build", "dask", 10_000, 20.0, 10_000),
            row("hybrid fit", "serial", 9900, None, 10_000)]                      # the big fit failed
    n, total, how = bf.end_to_end(rows)
    assert (n, total) == (1000, 8.0 + 4.0 + 3.0 + 2.0)
    assert how == "simulate (dask) 8 s + build (serial) 4 s + k_selection (serial) 3 s + hybrid fit (serial) 2 s"
    assert bf.end_to_end(rows[6:]) is None


@pytest.mark.slow
def test_quick_run_table(bf, capsys) -> None:
    """The whole ``--quick`` path: one simulated driver (40 events), 300 and 2000 resampled (a few minutes
    on a busy 2-core machine: the twin steps one batch of episodes for up to 240 simulated seconds)."""
    rows = bf.main(["--quick", "--no-csv"])
    check_rows(bf, rows, complete=True)
    assert [r["stage"] for r in rows] == ["simulate", "build"] + FIT_STAGES * 3
    assert [r["data"] for r in rows] == ["simulated"] * 7 + ["resampled"] * 10
    assert [r["n_events"] for r in rows[7:]] == [300] * 5 + [2000] * 5
    assert all(r["exponent"] is not None for r in rows[2:] if r["stage"] != "k_selection exact" and r["wall_s"])
    out = capsys.readouterr().out
    assert out.startswith("| stage | backend | data | n_events |") and "benchmark wall time" in out


def test_exponents_over_the_large_sizes_only(bf) -> None:
    rows = [{"stage": "build", "backend": "dask", "n_events": n, "wall_s": w}
            for n, w in ((100, 50.0), (1000, 10.0), (10_000, 100.0))]        # start-up cost at the smallest size
    bf.add_exponents(rows)
    assert rows[0]["exponent"] == 0.15                  # the least-squares slope of the three points: 0.1505
    bf.add_exponents(rows, n_min=1000)
    assert [r["exponent"] for r in rows] == [1.0, 1.0, 1.0]


def test_the_benchmark_twin_logs_what_the_build_reads(bf) -> None:
    from copacc.data.build import BuildConfig, build_channels
    cfg = bf.twin_config(1000)
    assert set(cfg.logger.channels) == build_channels(BuildConfig()) and cfg.logger.formats == ["parquet"]
    assert not cfg.logger.write_truth_state
