"""The EventSet builder's rules on known answers at their bounds, on a constructed 50 Hz log: the settings'
checks, the data-gap limit, the event-duration and log-span bounds, the action window's finiteness check,
the posted-limit fallback, a missing window channel, the nearest grid point, the windowed grid's step,
and which reader a log gets.

Written for mutants of ``copacc/data/build.py`` that the data-path tests let survive (``make mutants``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from copacc.data.build import BuildConfig, _grid_step, _nearest, events_from_frame, read_log
from copacc.data.features import REQUIRED_CHANNELS
from copacc.data.ingest.channel_map import ChannelMapError
from copacc.data.ingest.raw import RawLog
from copacc.data.ingest.sync import synchronise

DUR = 40.0


def _log(gap: tuple[float, float] | None = None, nan_accel_at: float | None = None, drop: tuple[str, ...] = (),
         gap_channel: str = "speed") -> RawLog:
    """A 100 Hz log of every required and window channel; ``gap``: no ``gap_channel`` samples in (a, b) s."""
    t = np.arange(0.0, DUR + 1e-9, 0.01)
    sig = {"speed": 25.0 + 0.05 * t, "target_rel_speed": np.full(len(t), -1.0), "target_distance": 50.0 - 0.1 * t,
           "acc_state": np.full(len(t), 3.0), "acc_set_speed": np.full(len(t), 33.0), "speed_limit": np.full(len(t), 36.0),
           "steering_angle": 0.1 * np.sin(t), "accel_long": 0.05 + 0.01 * np.sin(2 * t), "accel_lat": 0.02 * np.cos(t),
           "throttle": np.zeros(len(t)), "target_accel": np.zeros(len(t)), "yaw_rate": np.zeros(len(t))}
    if nan_accel_at is not None:
        sig["accel_long"][np.argmin(np.abs(t - nan_accel_at))] = np.nan
    out = {}
    for ch, v in sig.items():
        if ch in drop:
            continue
        keep = np.ones(len(t), bool) if gap is None or ch != gap_channel else ~((t > gap[0]) & (t < gap[1]))
        out[ch] = (t[keep], v[keep])
    # accel_long: a NaN is no value (as a channel map's ``nan: absent`` says), not a missing sample to bridge
    return RawLog("constructed", out, {"nan_absent": ["target_distance", "target_rel_speed", "target_accel",
                                                      "accel_long"]})


def _events(rows: list[tuple[float, float]], raw: RawLog | None = None, **cfg) -> tuple[list, list]:
    b = BuildConfig(**cfg)
    sf = synchronise(raw or _log(), b.rate_hz, b.max_gap_s)
    ann = pd.DataFrame([{"trip": "x", "event": i + 1, "t0": a, "t_end": e} for i, (a, e) in enumerate(rows)])
    return events_from_frame(sf, ann, "shared", "d0", b)


def test_the_build_settings_at_their_bounds() -> None:
    BuildConfig(rate_hz=0.5)
    BuildConfig(max_gap_s=1e-3)
    BuildConfig(profile_points=4)
    for bad in ({"rate_hz": 0.0}, {"max_gap_s": 0.0}, {"profile_points": 3}, {"profile_points": 4.5},
                {"table_layout": "tall"}):
        with pytest.raises(ValueError, match="build\\."):
            BuildConfig(**bad)
    assert BuildConfig(events={"min_override_s": 0.5}).events.min_override_s == 0.5
    assert BuildConfig().max_gap_s == 0.5 and BuildConfig().rate_hz == 50.0


def test_a_gap_longer_than_half_a_second_skips_the_event_a_shorter_one_is_bridged() -> None:
    rows, skipped = _events([(15.0, 25.0)], _log(gap=(20.0, 20.45)))
    assert len(rows) == 1 and not skipped
    rows, skipped = _events([(15.0, 25.0)], _log(gap=(20.0, 20.56)))
    assert not rows and "overlaps a data gap in speed" in skipped[0]["reason"]
    # a window channel the features do not read is checked for gaps too (its window would be bridged)
    rows, skipped = _events([(15.0, 25.0)], _log(gap=(12.0, 12.56), gap_channel="yaw_rate"))
    assert not rows and "overlaps a data gap in yaw_rate" in skipped[0]["reason"]


def test_durations_and_the_log_span_at_their_bounds() -> None:
    rows, skipped = _events([(10.0, 11.0), (10.0, 100.0)])
    assert [r["event"] for r in rows] == [1] and "outside the log span" in skipped[0]["reason"]
    rows, skipped = _events([(10.0, 10.99)])
    assert not rows and "duration 0.99 s outside [1, 90]" in skipped[0]["reason"]
    rows, _ = _events([(6.0, 36.0)], events={"max_duration_s": 30.0})      # exactly 30 s: kept
    assert len(rows) == 1
    rows, skipped = _events([(5.0, 10.0), (4.98, 10.0), (30.0, DUR), (30.0, DUR + 0.02)])
    assert [r["event"] for r in rows] == [1, 3]                # the window may start / end at the log's ends
    assert all("outside the log span" in s["reason"] for s in skipped)


def test_only_the_action_window_s_acceleration_must_be_finite() -> None:
    rows, _ = _events([(15.0, 25.0)], _log(nan_accel_at=25.5))      # half a second after t_end: kept
    assert len(rows) == 1
    rows, skipped = _events([(15.0, 25.0)], _log(nan_accel_at=24.0))
    assert not rows and "non-finite longitudinal acceleration" in skipped[0]["reason"]
    for at in (25.0, 24.98):                                   # the window's last grid point, and the one before
        rows, skipped = _events([(15.0, 25.0)], _log(nan_accel_at=at))
        assert not rows and "non-finite longitudinal acceleration" in skipped[0]["reason"], at
    rows, _ = _events([(15.0, 25.0)], _log(nan_accel_at=25.02))       # the first grid point after it
    assert len(rows) == 1


def test_the_posted_limit_stands_in_for_a_missing_speed_limit_channel() -> None:
    raw = _log(drop=("speed_limit",))
    raw.signals["acc_state"] = (raw.signals["acc_state"][0], np.zeros(len(raw.signals["acc_state"][0])))   # ACC off
    rows, _ = _events([(15.0, 25.0)], raw, speed_limit_kmh=100.0)
    assert rows[0]["x"][3] == pytest.approx(100.0 / 3.6 - (25.0 + 0.05 * 15.0), abs=1e-6)    # deficit to the limit
    with pytest.raises(ValueError, match=r"\['speed_limit'\] missing .*\(or set build\.speed_limit_kmh\)$"):
        _events([(15.0, 25.0)], raw)
    with pytest.raises(ValueError, match=r"\['accel_lat'\] missing .*in the channel map$"):   # no hint for others
        _events([(15.0, 25.0)], _log(drop=("accel_lat",)))


def test_a_window_channel_the_log_lacks_is_nan_in_the_window() -> None:
    rows, _ = _events([(15.0, 25.0)], _log(drop=("yaw_rate",)))
    w = BuildConfig().window_channels
    win = rows[0]["window"]
    assert np.isnan(win[w.index("yaw_rate")]).all() and np.isfinite(win[w.index("speed")]).all()


def test_the_nearest_grid_point_is_argmin_with_the_first_of_two() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    for x in (-1.0, 0.0, 0.5, 0.6, 1.0, 1.5, 2.9, 3.0, 7.0):
        assert _nearest(t, x) == int(np.argmin(np.abs(t - x))), x
    g = np.sort(np.random.default_rng(0).uniform(0, 100, 500))
    for x in np.random.default_rng(1).uniform(-5, 105, 200):
        assert _nearest(g, x) == int(np.argmin(np.abs(g - x)))


def test_a_windowed_grid_has_the_whole_grid_s_step() -> None:
    raw = _log()
    full = synchronise(raw, 50.0, 0.5)
    part = synchronise(raw, 50.0, 0.5, windows=[(10.0, 12.0), (30.0, 31.0)])
    assert len(part.t) < len(full.t) and part.span == (float(full.t[0]), float(full.t[-1]))
    assert _grid_step(part) == float(np.median(np.diff(full.t)))
    one = synchronise(RawLog("one", {"speed": (np.array([5.0]), np.array([1.0]))}), 50.0, 0.5)
    assert _grid_step(one) == 0.0
    two = synchronise(RawLog("two", {"speed": (np.array([5.0, 5.02]), np.array([1.0, 1.0]))}), 50.0, 0.5)
    assert len(two.t) == 2 and _grid_step(two) == pytest.approx(0.02, rel=1e-9)     # two grid points: one step


def test_which_reader_a_log_gets(small_ds, tmp_path: Path) -> None:
    from copacc.data.ingest.readers_table import identity_map
    twin = small_ds.root / "logs" / f"{small_ds.trips['trip'].iloc[0]}.parquet"
    projected = read_log(twin, None, BuildConfig(), {"speed", "throttle"})
    assert set(projected.signals) == {"speed", "throttle"}
    mapped = read_log(twin, identity_map(), BuildConfig(), {"speed"})      # a map of one's own: every channel
    assert set(REQUIRED_CHANNELS) <= set(mapped.signals)
    (tmp_path / "x.log").write_text("")
    with pytest.raises(ChannelMapError, match="needs build.dbc_paths"):
        read_log(tmp_path / "x.log", identity_map(), BuildConfig())
    pd.DataFrame({"t": [0.0, 1.0], "speed": [1.0, 2.0]}).to_csv(tmp_path / "y.csv", index=False)
    with pytest.raises(ChannelMapError, match="a channel map is needed"):
        read_log(tmp_path / "y.csv", None, BuildConfig())
    with pytest.raises(ValueError, match="unknown log format '.txt'"):
        read_log(tmp_path / "z.txt", identity_map(), BuildConfig())
