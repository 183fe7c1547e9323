"""The event rules on known answers at their bounds: the mode of a shared-control event, the settings'
checks, and the annotation and trips tables' errors naming the first bad row.

Written for mutants of ``copacc/data/events.py`` that the data-path tests let survive (``make mutants``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from copacc.data.events import AnnotationError, EventConfig, classify_mode, read_annotations, read_trips

DT = 0.02
T = np.arange(0.0, 10.0 + DT / 2, DT)          # 50 Hz, 10 s


def _frame(state: float = 3.0, throttle: float = 0.0, pressed: tuple[float, float] = (0.0, 0.0)) -> dict:
    """ACC ``state`` throughout; ``throttle`` % over the ``pressed`` span (s), 0 elsewhere."""
    thr = np.where((T >= pressed[0]) & (T < pressed[1]), throttle, 0.0)
    return {"acc_state": np.full(len(T), state), "throttle": thr}


def _mode(frame: dict, trip_type: str = "shared", t0: float = 2.0, t_end: float = 8.0, **cfg) -> str:
    return classify_mode(trip_type, T, frame, t0, t_end, EventConfig(**cfg))


def test_the_mode_of_a_shared_event_at_the_rule_s_bounds() -> None:
    # the default rule: throttle above 2 % with the ACC engaged (2, 3, 4) for at least 0.3 s
    assert _mode(_frame(3, 5.0, (3.0, 3.3))) == "override"            # 15 samples: 0.30 s
    assert _mode(_frame(3, 5.0, (3.0, 3.28))) == "accepted_acc"       # 14 samples: 0.28 s
    assert _mode(_frame(3, 2.0, (3.0, 6.0))) == "accepted_acc"        # 2 % is not above the threshold
    assert _mode(_frame(3, 2.01, (3.0, 6.0))) == "override"
    for engaged in (2, 3, 4):
        assert _mode(_frame(engaged, 5.0, (3.0, 6.0))) == "override", engaged
    assert _mode(_frame(1, 5.0, (3.0, 6.0))) == "accepted_acc"        # the ACC off: the throttle is no override
    assert _mode(_frame(4)) == "override"                             # the override state alone counts
    # the action window is [t0, t_end], both ends included: a press only outside it does not count
    assert _mode(_frame(3, 5.0, (8.02, 9.0))) == "accepted_acc"
    assert _mode(_frame(3, 5.0, (0.0, 1.98))) == "accepted_acc"
    assert _mode(_frame(3, 5.0, (7.72, 8.02)), t_end=8.0) == "override"   # 8.0 itself: the 15th sample


def test_the_override_time_and_the_window_start_at_their_exact_bounds() -> None:
    """On a grid whose step is exact in binary (0.25 s): pressed for exactly min_override_s is an
    override; the sample at t0 itself counts."""
    t = np.arange(0.0, 10.0 + 0.125, 0.25)
    fr = lambda a, b: {"acc_state": np.full(len(t), 3.0), "throttle": np.where((t >= a) & (t < b), 5.0, 0.0)}
    cfg = EventConfig(min_override_s=0.5)
    assert classify_mode("shared", t, fr(3.0, 3.5), 2.0, 8.0, cfg) == "override"          # 2 samples x 0.25 s
    assert classify_mode("shared", t, fr(3.0, 3.25), 2.0, 8.0, cfg) == "accepted_acc"     # 1 sample
    assert classify_mode("shared", t, fr(2.0, 2.5), 2.0, 8.0, cfg) == "override"          # t0 and the next one
    assert _mode(_frame(3, 5.0, (2.0, 2.3))) == "override"                               # 50 Hz: 2.00 ... 2.28


def test_an_auto_trip_without_the_acc_is_manual_and_with_it_shared() -> None:
    assert _mode(_frame(4), trip_type="auto") == "override"           # 4 (override) is an engaged state too
    assert _mode(_frame(0, 5.0, (3.0, 6.0)), trip_type="auto") == "manual"
    assert _mode(_frame(3, 5.0, (3.0, 6.0)), trip_type="auto") == "override"
    assert _mode(_frame(3), trip_type="auto") == "accepted_acc"
    assert _mode(_frame(3), trip_type="manual") == "manual" and _mode(_frame(0), trip_type="forced_acc") == "forced_acc"
    with pytest.raises(ValueError, match="trip type 'car'"):
        _mode(_frame(3), trip_type="car")


def test_the_event_settings_at_their_bounds() -> None:
    EventConfig(throttle_threshold_pct=0.0)
    EventConfig(throttle_threshold_pct=100.0)
    EventConfig(min_override_s=0.0)
    EventConfig(min_duration_s=0.0, max_duration_s=0.5)
    assert EventConfig(context_s=0.5).context_s == 0.5                # any positive context length
    for bad in ({"context_s": 0.0}, {"throttle_threshold_pct": -0.1}, {"throttle_threshold_pct": 100.1},
                {"min_override_s": -0.01}, {"min_duration_s": -1.0}, {"min_duration_s": 5.0, "max_duration_s": 5.0}):
        with pytest.raises(ValueError, match="events\\."):
            EventConfig(**bad)


def _ann(tmp_path: Path, rows: list[tuple]) -> Path:
    p = tmp_path / "ann.csv"
    pd.DataFrame(rows, columns=["trip", "event", "t0", "t_end"]).to_csv(p, index=False)
    return p


def test_annotation_errors_name_the_first_bad_row(tmp_path: Path) -> None:
    good = ("t1", 1, 1.0, 5.0)
    cases = [([good, ("t1", None, 1.0, 5.0), ("t1", None, 2.0, 6.0)], r"row 2 .*the event id is empty"),
             ([good, ("t1", 2, "x", 5.0), ("t1", 3, "y", 5.0)], r"row 2 .*t0 = 'x'"),
             ([good, ("t1", 2, 4.0, 3.0), ("t1", 3, 9.0, 8.0)], r"row 2 .*t_end = 3.0 must be after t0 = 4.0"),
             ([good, ("t1", 1, 2.0, 6.0), ("t1", 1, 3.0, 7.0)], r"row 2: \(trip t1, event 1\) appears twice"),
             ([good, (None, 2, 1.0, 5.0), (None, 3, 1.0, 5.0)], r"row 2: the trip is empty")]
    for rows, msg in cases:
        with pytest.raises(AnnotationError, match=msg):
            read_annotations(_ann(tmp_path, rows))
    df = read_annotations(_ann(tmp_path, [good, ("t2", 4, 2.0, 3.5)]))
    assert list(df.columns) == ["trip", "event", "t0", "t_end"] and list(df.index) == [0, 1]


def test_trips_table_errors_name_the_first_bad_row_and_the_table_is_clean(tmp_path: Path) -> None:
    with pytest.raises(AnnotationError, match=r"row 2: column 'trip_type' is empty"):
        read_trips(pd.DataFrame({"trip": ["a", "b", "c"], "trip_type": ["manual", None, None]}))
    out = read_trips(pd.DataFrame({"trip": ["a", "b"], "trip_type": ["manual", "shared"]}, index=[7, 9]))
    assert list(out.index) == [0, 1] and list(out.columns) == ["trip", "trip_type"]
