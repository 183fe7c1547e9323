"""Fuzz test of the EventSet build (hypothesis): random logs and annotations, never a silent loss.

Each example writes one car-style log (wide or long CSV; 10-100 Hz) and damages it at random:
gaps, NaN runs, out-of-enumeration ``acc_state`` values, shuffled rows, duplicated stamps, a NaN
timestamp. Invariants:

* the build finishes, or raises a copacc error whose message names the file (or the folder);
* kept + skipped = annotated, and every skip has a reason;
* every kept event has finite features and profile, and a mode of the enumeration;
* an event whose windows the damage did not touch (only the whole-log reordering) has exactly the
  features, profile and mode of the same event built from the undamaged log — no event's mode or
  features depend on a NaN elsewhere.

Bounded: ``max_examples`` below (about 10 s in ``make test``); ``COPACC_FUZZ_EXAMPLES`` raises it.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from copacc.data.build import BuildConfig, build_eventset
from copacc.data.events import MODES
from copacc.data.ingest.channel_map import ChannelMap
from tests.helpers import UNITS

N_EXAMPLES = int(os.environ.get("COPACC_FUZZ_EXAMPLES", "25"))
CM = ChannelMap("fuzzcar", {c: {"source": f"CAN_{c}", "unit": u} for c, u in UNITS.items()})
TRIPS = pd.DataFrame({"trip": ["car1"], "trip_type": ["shared"]})


def _log(duration: float, rate: float) -> pd.DataFrame:
    t = np.round(np.arange(0, duration, 1 / rate), 6)
    return pd.DataFrame({"t": t, "CAN_speed": 100 + 10 * np.sin(t / 10), "CAN_target_distance": 60 + 5 * np.sin(t / 7),
                         "CAN_target_rel_speed": -5 + 0 * t, "CAN_acc_state": np.where(t > 25, 3, 2),
                         "CAN_acc_set_speed": 120 + 0 * t, "CAN_speed_limit": 130 + 0 * t,
                         "CAN_steering_angle": np.sin(t), "CAN_accel_long": np.cos(t / 10) / 9.80665 / 3.6,
                         "CAN_accel_lat": 0.1 * np.sin(t), "CAN_throttle": np.where((t % 17) < 4, 30.0, 0.0)})


@st.composite
def cases(draw: st.DrawFn) -> dict:
    duration = draw(st.floats(30, 70))
    rate = draw(st.sampled_from([10.0, 20.0, 50.0, 100.0]))
    n_ev = draw(st.integers(1, 6))
    events = []
    for e in range(n_ev):
        t0 = draw(st.floats(-5, duration + 5))
        events.append(("car1", e + 1, round(t0, 3), round(t0 + draw(st.floats(0.05, 100)), 3)))
    damage = draw(st.lists(st.tuples(st.sampled_from(["gap", "nan", "enum"]), st.floats(0, 1), st.floats(0.01, 4),
                                     st.sampled_from(sorted(UNITS))), max_size=4))
    return {"duration": duration, "rate": rate, "events": events, "damage": damage,
            "layout": draw(st.sampled_from(["wide", "long"])), "shuffle": draw(st.booleans()),
            "dup": draw(st.integers(0, 3)), "nan_stamp": draw(st.booleans())}


def _damaged(df: pd.DataFrame, case: dict) -> tuple[pd.DataFrame, list[tuple[float, float]]]:
    df = df.copy()
    touched = []
    for kind, where, length, ch in case["damage"]:
        a = where * case["duration"]
        b = a + length
        sel = (df["t"] >= a) & (df["t"] <= b)
        touched.append((a - 1 / case["rate"], b + 1 / case["rate"]))
        if kind == "gap":
            df = df[~sel]
        elif kind == "nan":
            df.loc[sel, f"CAN_{ch}"] = np.nan
        else:
            df.loc[sel, "CAN_acc_state"] = 7
    rng = np.random.default_rng(len(df))
    if case["dup"]:
        df = pd.concat([df, df.iloc[rng.integers(0, len(df), case["dup"])]])
    if case["shuffle"]:
        df = df.sample(frac=1.0, random_state=1)
    if case["nan_stamp"]:
        df = df.copy()
        k = int(rng.integers(0, len(df)))
        touched.append((float(df["t"].iloc[k]) - 1 / case["rate"], float(df["t"].iloc[k]) + 1 / case["rate"]))
        df.iloc[k, 0] = np.nan
    return df, touched


def _write(df: pd.DataFrame, folder: Path, layout: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    out = df if layout == "wide" else df.melt(id_vars="t", var_name="signal", value_name="value")
    out.to_csv(folder / "car1.csv", index=False)


def _build(folder: Path, ann: pd.DataFrame, layout: str):
    return build_eventset(folder, ann, CM, trips=TRIPS, cfg=BuildConfig(table_layout=layout), progress=False)


@settings(max_examples=N_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(case=cases())
def test_build_never_loses_an_event_silently(case: dict) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        clean = _log(case["duration"], case["rate"])
        ann = pd.DataFrame(case["events"], columns=["trip", "event", "t0", "t_end"])
        bad, touched = _damaged(clean, case)
        _write(bad, root / "bad", case["layout"])
        try:
            es, rep = _build(root / "bad", ann, case["layout"])
        except (ValueError, OSError) as err:                  # a copacc error, naming the file or the folder
            assert str(root / "bad") in str(err), err
            return
        assert rep.kept + len(rep.skipped) == len(ann)
        assert rep.skipped["reason"].str.len().gt(10).all()
        assert set(es.event) | set(rep.skipped["event"]) == set(ann["event"])
        assert np.isfinite(es.contexts).all() and np.isfinite(es.profiles).all()
        assert set(es.mode) <= set(MODES)
        _write(clean, root / "clean", case["layout"])
        try:
            ref, _ = _build(root / "clean", ann, case["layout"])
        except ValueError:                                     # nothing usable in the clean log either
            return
        for i, e in enumerate(es.event):
            r = ann.set_index("event").loc[e]
            lo, hi = r["t0"] - 5.6, r["t_end"] + 0.6
            if any(a < hi and b > lo for a, b in touched):
                continue
            j = np.flatnonzero(ref.event == e)
            assert len(j) == 1, f"event {e} kept from the damaged log but not from the clean one"
            assert ref.mode[j[0]] == es.mode[i]
            np.testing.assert_allclose(es.contexts[i], ref.contexts[j[0]], rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(es.profiles[i], ref.profiles[j[0]], rtol=1e-9, atol=1e-9)
