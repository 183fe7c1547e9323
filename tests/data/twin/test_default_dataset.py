"""Properties of the twin's data sets, checked on their files and truth: the invariants (no contact, the
ACC's limits, lane changes, channel rates and enumerations, MDF4 = Parquet, the annotator) on the small
twin of the fast tier and on the default twin (slow); the calibrated figures (event counts, intent
levels, where overrides happen) on the default twin (223 events, seed 0), slow."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from copacc.data.channels import CHANNELS
from copacc.data.twin.config import TwinConfig
from copacc.data.twin.dataset import TwinDataset
from copacc.data.twin.logger import GROUPS, read_twin_parquet

CFG = TwinConfig()


@pytest.fixture(params=["small", pytest.param("default", marks=pytest.mark.slow)])
def twin(request) -> TwinDataset:
    """The small twin (fast tier) and the default twin (slow): the invariants hold for both."""
    return request.getfixturevalue(f"{request.param}_ds")


def _truth(ds: TwinDataset, trip: str) -> pd.DataFrame:
    return pd.read_parquet(ds.root / "truth" / f"{trip}_state.parquet")


@pytest.mark.slow   # calibrated on the default twin
def test_event_counts_match_the_paper_structure(default_ds: TwinDataset) -> None:
    by_mode = default_ds.events["mode"].value_counts()
    assert by_mode["forced_acc"] == 55
    assert by_mode["manual"] == 88
    # paper: 52 shared-control overrides; the twin's count is emergent, within +-10
    assert 42 <= by_mode["override"] <= 62
    assert by_mode["override"] + by_mode["accepted_acc"] == 80
    assert len(default_ds.annotations) == 223


def test_no_collision_and_acc_time_headway_floor(twin: TwinDataset) -> None:
    for trip in twin.trips["trip"]:
        st = _truth(twin, trip)
        for col in ("lead_clearance", "lane1_clearance"):
            clear = st[col].dropna()
            assert len(clear) > 0
            assert clear.min() > 0.0, f"{trip}: contact with {col}"
        following = st["acc_state"] == 3
        if following.any():
            thw = (st["target_distance"] / st["speed"])[following]
            assert thw.min() >= 1.0, f"{trip}: time headway {thw.min():.2f} s in ACC following"


def test_acc_request_within_its_limits(twin: TwinDataset) -> None:
    acc = CFG.acc
    for trip in twin.trips.query("trip_type != 'manual'")["trip"]:
        st = _truth(twin, trip)
        req = st["acc_accel_request"].to_numpy(float)
        cap = np.interp(st["speed"].to_numpy(float), acc.accel_max_speeds_mps, acc.accel_max_mps2)
        assert np.all(req <= cap + 0.02)     # +0.02: speed changes within a step move the cap
        assert np.all(req >= acc.decel_min_mps2 - 1e-6)
        ep = st["event"].to_numpy() >= 0     # inside encounters (the cruise blends are not ACC-controlled)
        jerk = np.abs(np.diff(req)) / CFG.sim.dt_s
        assert jerk[ep[1:] & ep[:-1]].max() <= acc.jerk_max_mps3 + 1e-3


def test_lane_changes_take_the_configured_time(twin: TwinDataset) -> None:
    ev = twin.events
    d = CFG.driver
    assert ev["lane_change_s"].between(d.lane_change_min_s, d.lane_change_max_s).all()
    W = CFG.traffic.lane_width_m
    for trip, g in ev.groupby("trip"):
        st = _truth(twin, trip)
        y = st["lateral_position"].to_numpy(float)
        for _, e in g.iterrows():
            k0 = int(round(e["t0_s"] / CFG.sim.dt_s))
            k1 = int(round((e["t0_s"] + e["lane_change_s"]) / CFG.sim.dt_s))
            assert y[k1] - y[k0] == pytest.approx(W, abs=0.5)         # one lane over, wander aside (measured <= 0.40 m)
            assert st["lane_id"].iloc[k0] == 0 and st["lane_id"].iloc[k1] == 1


@pytest.mark.slow   # calibrated on the default twin
def test_each_intent_produces_its_acceleration_level(default_ds: TwinDataset) -> None:
    ev = default_ds.events
    own = ev[ev["mode"].isin(["manual", "override"])]          # the driver's own acceleration
    peak = own.groupby("intent")["peak_accel_mps2"].mean()
    assert peak["flying"] < 0.6          # passive; from a following stretch it still gains the 10 km/h margin
    assert 0.6 <= peak["moderate"] <= 1.2
    assert peak["aggressive"] >= 1.3
    assert peak["flying"] < peak["moderate"] < peak["aggressive"]
    # where the ACC drove (forced, accepted) the peak stays within the ACC's speed-dependent cap (at the
    # speed of t0, the lowest of the passing phase: the cap falls with speed), lag and grade aside
    acc = ev[ev["mode"].isin(["forced_acc", "accepted_acc"])]
    cap = np.interp(acc["speed_t0_mps"], CFG.acc.accel_max_speeds_mps, CFG.acc.accel_max_mps2)
    assert (acc["peak_accel_mps2"] <= cap + 0.15).all()
    # ... and mostly near its gentle re-acceleration after the target loss (median)
    assert acc["peak_accel_mps2"].median() < CFG.acc.reacc_accel_max_mps2 + 0.15


@pytest.mark.slow   # calibrated on the default twin
def test_overrides_happen_stuck_and_slow_as_in_the_paper(default_ds: TwinDataset) -> None:
    ev = default_ds.events
    ovr, acc = ev[ev["mode"] == "override"], ev[ev["mode"] == "accepted_acc"]
    deficit = lambda e: (130 - 5) / 3.6 - e["speed_t0_mps"]
    assert deficit(ovr).median() > deficit(acc).median()
    assert ovr["speed_t0_mps"].median() < acc["speed_t0_mps"].median()
    assert ovr["gap_t0_m"].median() < acc["gap_t0_m"].median()


def test_forced_acc_trip_has_no_pedal_input(twin: TwinDataset) -> None:
    trip = twin.trips.query("trip_type == 'forced_acc'")["trip"].iloc[0]
    logs = read_twin_parquet(twin.root / "logs" / f"{trip}.parquet")
    assert len(logs["pedals"]) > 1000
    assert (logs["pedals"]["throttle"] == 0).all()
    assert (logs["pedals"]["brake"] == 0).all()
    # ... while the driver would have overridden in some of its encounters
    assert twin.events.query("mode == 'forced_acc'")["would_override"].sum() > 10
    # and the shared trip does have throttle
    shared = twin.trips.query("trip_type == 'shared'")["trip"].iloc[0]
    assert (read_twin_parquet(twin.root / "logs" / f"{shared}.parquet")["pedals"]["throttle"] > 0).any()


def test_discrete_channels_hold_only_their_enum_values(twin: TwinDataset) -> None:
    for trip in twin.trips["trip"]:
        logs = read_twin_parquet(twin.root / "logs" / f"{trip}.parquet")
        for g, chans in GROUPS.items():
            for ch in chans:
                if CHANNELS[ch].kind == "discrete":
                    vals = set(logs[g][ch].dropna().astype(int).unique())
                    assert vals <= set(CHANNELS[ch].values), f"{trip}/{ch}: {vals}"


def test_every_channel_has_its_configured_rate(twin: TwinDataset) -> None:
    rates = CFG.logger.rates_hz
    for trip, dur in zip(twin.trips["trip"], twin.trips["duration_s"]):
        logs = read_twin_parquet(twin.root / "logs" / f"{trip}.parquet")
        for g, df in logs.items():
            t = df["t"].to_numpy()
            assert np.all(np.diff(t) > 0), f"{trip}/{g}: timestamps not increasing"
            assert np.median(np.diff(t)) == pytest.approx(1 / rates[g], rel=0.02), f"{trip}/{g}"
            expected = dur * rates[g] * (1 - CFG.logger.drop_prob)
            if g == "map":               # messages only where the map covers the road
                expected *= np.isfinite(_truth(twin, trip)["map_curvature"]).mean()
            assert len(t) == pytest.approx(expected, rel=0.01, abs=3), f"{trip}/{g}"


def test_mdf4_holds_the_same_samples_as_parquet(twin: TwinDataset) -> None:
    from asammdf import MDF

    trip = twin.trips["trip"].iloc[2]
    logs = read_twin_parquet(twin.root / "logs" / f"{trip}.parquet")
    with MDF(twin.root / "logs" / f"{trip}.mf4") as mdf:
        for g, chans in GROUPS.items():
            for ch in chans:
                sig = mdf.get(ch)
                np.testing.assert_allclose(sig.timestamps, logs[g]["t"].to_numpy())
                np.testing.assert_array_equal(sig.samples, logs[g][ch].to_numpy(sig.samples.dtype))
                assert sig.unit == CHANNELS[ch].unit


def test_annotations_are_close_to_the_truth(twin: TwinDataset) -> None:
    ev, ann = twin.events, twin.annotations
    assert list(ann.columns) == ["trip", "event", "t0", "t_end"]
    err = np.abs(ann["t0"].to_numpy() - ev["t0_s"].to_numpy())
    assert 0 < err.mean() < 0.2 and err.max() < 0.6          # human annotator, sd 0.1 s
    assert (ann["t_end"] > ann["t0"]).all()
    assert (ann["t0"] >= 5.0).all()                           # room for the 5 s context window


def test_manual_driving_never_brakes_hard(twin: TwinDataset) -> None:
    # the old twin's IDM engaged late: 6 of 88 manual encounters braked at -2 to -3.3 m/s^2
    trip = twin.trips.query("trip_type == 'manual'")["trip"].iloc[0]
    st = _truth(twin, trip)
    worst = st[st["event"] > 0].groupby("event")["accel_long"].min()
    n_manual = int((twin.events["trip"] == trip).sum())
    assert len(worst) == n_manual and worst.min() > -2.5           # measured -1.94 m/s^2 (default twin)
