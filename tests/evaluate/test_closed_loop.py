"""The closed loop's known answers and its safety invariant, on a small shared-control trip of the twin.

One data set (a 12-overtake shared trip) and two simulated batches serve every test of the module:
batch A runs the generic ACC, the oracle (with and without the overtaking assist) and absurd
references (huge, hugely negative, NaN, impossible durations) side by side; batch B a policy that
returns profiles of the wrong shape.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from copacc.data.twin.config import LoggerConfig, TripConfig, TwinConfig
from copacc.data.twin.dataset import chosen_episodes, simulate_dataset, trip_encounters
from copacc.data.twin.simulate import simulate_batch
from copacc.evaluate.closed_loop import ClosedLoopConfig, DurationModel, ReferenceTable, episode_metrics, summarise
from copacc.run.closed_loop import fold_of, simulate_controllers

SEED = 3
N_EVENTS = 12


@pytest.fixture(scope="module")
def trip(tmp_path_factory: pytest.TempPathFactory):
    cfg = dataclasses.replace(TwinConfig(), trips={"s": TripConfig("shared", N_EVENTS)},
                              logger=LoggerConfig(formats=["parquet"], write_truth_state=False))
    ds = simulate_dataset(cfg, SEED, tmp_path_factory.mktemp("cl-trip"), progress=False)
    return cfg, ds.events.sort_values("event").reset_index(drop=True)


@pytest.fixture(scope="module")
def batch_a(trip):
    cfg, ev = trip
    pos, des, dur = ev.episode.to_numpy(), np.stack(ev.desired_profile), ev.duration_s.to_numpy()
    m = len(pos)
    bad_dur = np.where(np.arange(m) % 2 == 0, -1.0, np.inf)
    refs = {"oracle": (pos, des, dur, np.nan, False),
            "oracle_assist": (pos, des, dur, 0.8, False),
            "huge_assist": (pos, np.full((m, 50), 1e6), np.full(m, 60.0), 0.8, False),
            "negative": (pos, np.full((m, 50), -1e6), np.full(m, 60.0), np.nan, False),
            "nan": (pos, np.where(np.arange(50) == 7, np.nan, 1.0) * np.ones((m, 1)), dur, np.nan, False),
            "bad_duration": (pos, des, bad_dur, np.nan, False)}
    res, n = simulate_controllers(cfg, SEED, "s", refs)
    margin = cfg.acc.reference_speed_margin_kmh / 3.6
    per = {name: episode_metrics(res, i * n + pos, margin) for i, name in enumerate(["generic", *refs])}
    return res, n, pos, per


def test_generic_controller_reproduces_the_logged_trip(trip, batch_a) -> None:
    _, ev = trip
    res, n, pos, per = batch_a
    np.testing.assert_array_equal(chosen_episodes(res.complete[:n], N_EVENTS), pos)
    np.testing.assert_array_equal(res.overridden[pos], ev.overridden.to_numpy(bool))
    np.testing.assert_allclose((res.t_end_s - res.t0_s)[pos], ev.duration_s.to_numpy(), atol=1e-6)
    assert per["generic"]["overridden"].mean() == pytest.approx(ev.overridden.mean())
    assert ev.overridden.mean() >= 0.3          # the trip has overrides for the oracle to remove


def test_oracle_with_the_assist_removes_the_overrides_and_keeps_every_limit(batch_a) -> None:
    _, _, _, per = batch_a
    assert per["oracle_assist"]["overridden"].mean() <= 0.1
    assert per["oracle_assist"]["overridden"].mean() < per["generic"]["overridden"].mean()
    for name in ("oracle", "oracle_assist"):
        assert not per[name]["collision"].any() and (per[name]["limit_violation_steps"] == 0).all()
        assert per[name]["complete"].all()


def test_absurd_references_are_clipped_or_refused_and_never_unsafe(batch_a) -> None:
    res, n, pos, per = batch_a
    for name in ("huge_assist", "negative", "nan", "bad_duration"):
        p = per[name]
        assert not p["collision"].any(), name
        assert (p["limit_violation_steps"] == 0).all(), name
    assert (per["huge_assist"]["reference"] == "clipped").all()
    assert (per["negative"]["reference"] == "clipped").all()
    assert (per["nan"]["reference"] == "refused").all()
    assert per["nan"]["reference_reason"].str.contains("non-finite").all()
    assert (per["bad_duration"]["reference"] == "refused").all()
    assert per["bad_duration"]["reference_reason"].str.contains("duration").all()
    # a refused reference leaves the generic ACC: the overtakes as logged
    np.testing.assert_array_equal(per["nan"]["overridden"], per["generic"]["overridden"])
    # the huge reference is held to 2.0 m/s^2 and to the set speed + the margin: the ACC's request never exceeds them
    req = res.rec["acc_accel_request"][:, 3 * n + pos]
    assert req.max() <= 2.0 + 1e-9
    s = summarise(per["nan"], "nan")
    assert s["closed_loop/nan/references_refused"] == N_EVENTS and s["closed_loop/nan/references_clipped"] == 0


@pytest.mark.slow  # one more simulation; tests/data/twin/test_policy_hook.py covers the refusal in the fast suite
def test_a_policy_of_the_wrong_shape_is_refused_not_raised(trip) -> None:
    cfg, ev = trip
    enc, drv, seeds = trip_encounters(cfg, SEED, "s")
    short = lambda ctx: (np.ones((len(ctx["episode"]), 1)), np.ones(len(ctx["episode"])))
    res = simulate_batch(enc, cfg, drv, seeds, policy=short)
    pos = ev.episode.to_numpy()
    per = episode_metrics(res, pos, cfg.acc.reference_speed_margin_kmh / 3.6)
    assert (per["reference"] == "refused").all() and per["reference_reason"].str.contains("shape").all()
    np.testing.assert_array_equal(res.overridden[pos], ev.overridden.to_numpy(bool))
    assert not per["collision"].any() and (per["limit_violation_steps"] == 0).all()


def test_reference_table_duration_model_folds_and_config() -> None:
    t = ReferenceTable(np.arange(12.0).reshape(4, 3), np.array([1.0, 2.0, 3.0, 4.0]))
    P, D = t({"episode": np.array([3, 1])})
    assert P.tolist() == [[9.0, 10.0, 11.0], [3.0, 4.0, 5.0]] and D.tolist() == [4.0, 2.0]
    X = np.array([[0.0], [1.0], [10.0], [11.0]])
    d = DurationModel(n_neighbors=2).fit(X, np.array([4.0, 16.0, 30.0, 30.0]))
    np.testing.assert_allclose(d.predict(np.array([[0.5], [10.5]])), [8.0, 30.0])   # geometric means
    f = fold_of(np.array([1, 1, 1, 0, 0, 0, 1, 0, 1, 0], bool), 2, seed=0)
    assert sorted(np.bincount(f)) == [5, 5] and all(np.bincount(f[np.arange(10) % 2 == 0]) > 0)
    with pytest.raises(ValueError, match="closed_loop.n_folds"):
        ClosedLoopConfig(n_folds=1)
    with pytest.raises(ValueError, match="closed_loop.assist_time_gap_s"):
        ClosedLoopConfig(assist_time_gap_s=0.1)
