"""Bad input to the EventSet build: a clear error, or a reported skip — never a silent loss."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from copacc.data.build import BuildConfig, MissingChannelError, build_eventset
from copacc.data.events import AnnotationError, read_annotations
from copacc.data.features import REQUIRED_CHANNELS
from copacc.data.ingest.channel_map import ChannelMap, ChannelMapError, load_channel_map
from tests.helpers import UNITS, write_annotations, write_car_log


def _car_map(**drop: bool) -> ChannelMap:
    """A car-style map: source names with a prefix and vehicle units."""
    return ChannelMap("testcar", {c: {"source": f"CAN_{c}", "unit": u} for c, u in UNITS.items() if c not in drop})


def test_car_log_is_converted_and_classified(tmp_path: Path) -> None:
    write_car_log(tmp_path / "car1.csv")
    ann = write_annotations(tmp_path / "ann.csv", [("car1", 1, 20.0, 28.0), ("car1", 2, 38.0, 50.0)])
    trips = pd.DataFrame({"trip": ["car1"], "trip_type": ["shared"], "driver": ["me"]})
    es, rep = build_eventset(tmp_path, ann, _car_map(), trips=trips, progress=False)
    assert es.n == 2 and rep.skipped.empty
    assert list(es.mode) == ["accepted_acc", "override"]
    x = es.contexts_frame()
    v20 = (100 + 10 * np.sin(2.0)) / 3.6
    assert x["ego_speed"].iloc[0] == pytest.approx(v20, abs=1e-3)             # km/h -> m/s
    assert x["speed_deficit"].iloc[0] == pytest.approx(120 / 3.6 - v20, abs=1e-3)
    assert x["inverse_ttc"].iloc[0] == pytest.approx((5 / 3.6) / 60, abs=1e-6)
    assert es.profiles[0, 0] == pytest.approx(np.cos(2.0) / 3.6, abs=1e-3)    # g -> m/s^2


def test_missing_required_channel_is_named(tmp_path: Path) -> None:
    write_car_log(tmp_path / "car1.csv")
    ann = write_annotations(tmp_path / "ann.csv", [("car1", 1, 20.0, 28.0)])
    cm = ChannelMap("testcar", {c: {"source": f"CAN_{c}", "unit": u} for c, u in UNITS.items()
                                if c != "throttle"})
    with pytest.raises(MissingChannelError, match="throttle"):
        build_eventset(tmp_path, ann, cm, progress=False)
    bad_src = ChannelMap("testcar", {**{c: {"source": f"CAN_{c}", "unit": u} for c, u in UNITS.items()},
                                     "throttle": {"source": "PedalPos", "unit": "%"}})
    with pytest.raises(ChannelMapError, match=r"car1.csv.*'throttle'.*PedalPos"):
        build_eventset(tmp_path, ann, bad_src, progress=False)
    assert set(REQUIRED_CHANNELS) <= set(UNITS)


def test_annotations_outside_the_log_and_gaps_are_skipped_with_reasons(tmp_path: Path, caplog) -> None:
    write_car_log(tmp_path / "car1.csv", gap=(44.0, 46.0))
    ann = write_annotations(tmp_path / "ann.csv", [("car1", 1, 2.0, 10.0), ("car1", 2, 55.0, 70.0), ("car1", 3, 40.0, 50.0),
                                     ("car1", 4, 20.0, 28.0)])
    with caplog.at_level(logging.WARNING):
        es, rep = build_eventset(tmp_path, ann, _car_map(), progress=False)
    assert list(es.event) == [4]
    reasons = dict(zip(rep.skipped["event"], rep.skipped["reason"]))
    assert "outside the log span" in reasons[1] and "outside the log span" in reasons[2]
    assert "data gap" in reasons[3]
    for e in (1, 2, 3):
        assert f"event {e}" in caplog.text
    assert es.meta["skipped"] and len(es.meta["skipped"]) == 3


def test_bad_annotations_are_rejected_with_the_row(tmp_path: Path) -> None:
    p = write_annotations(tmp_path / "a.csv", [("car1", 1, 20.0, 28.0), ("car1", 2, 30.0, 30.0)])
    with pytest.raises(AnnotationError, match=r"a.csv: row 2 .*t_end = 30.0 must be after t0"):
        read_annotations(p)
    pd.DataFrame({"trip": ["x"], "event": [1], "start": [1.0]}).to_csv(tmp_path / "b.csv", index=False)
    with pytest.raises(AnnotationError, match="missing column"):
        read_annotations(tmp_path / "b.csv")


def test_non_monotonic_timestamps_are_fixed_and_reported(tmp_path: Path) -> None:
    write_car_log(tmp_path / "car1.csv", shuffle=True)
    ann = write_annotations(tmp_path / "ann.csv", [("car1", 1, 20.0, 28.0)])
    es, rep = build_eventset(tmp_path, ann, _car_map(), progress=False)
    assert es.n == 1
    assert any("duplicated" in f and "car1.csv" in f for f in rep.fixes)


def test_unknown_unit_and_channel_are_rejected() -> None:
    with pytest.raises(ChannelMapError, match=r"channel 'speed': unknown unit 'furlong/fortnight'"):
        ChannelMap("car", {"speed": {"source": "v", "unit": "furlong/fortnight"}})
    with pytest.raises(ChannelMapError, match="not a canonical channel"):
        ChannelMap("car", {"velocity": {"source": "v", "unit": "m/s"}})
    with pytest.raises(ChannelMapError, match="not found"):
        load_channel_map("no_such_car")
    with pytest.raises(ValueError, match="build.rate_hz"):
        BuildConfig(rate_hz=0)
