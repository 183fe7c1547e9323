"""A keyed EventSet build (``build_eventset(..., task_dir=...)``): the same EventSet as the plain
build, a rerun reuses every trip, an interrupted build (a trip's result missing) redoes that trip
only, a changed log is rebuilt; on the Dask engine the result is the same."""

from __future__ import annotations

import os

import numpy as np
import pytest

from copacc.data.build import build_eventset
from copacc.engine import Engine


def test_a_keyed_build_resumes_with_the_missing_trips_only(small_ds, small_es, tmp_path) -> None:
    r = small_ds.root
    args = (r / "logs", r / "annotations.csv")
    tasks = tmp_path / "trips"
    es1, rep1 = build_eventset(*args, trips=r / "trips.csv", progress=False, task_dir=tasks)
    assert es1.fingerprint == small_es[0].fingerprint and rep1.reused_trips == []
    parts = sorted(tasks.glob("*.pkl"))
    assert len(parts) == 3                                   # one result per trip
    es2, rep2 = build_eventset(*args, trips=r / "trips.csv", progress=False, task_dir=tasks)
    assert sorted(rep2.reused_trips) == ["d000_trip1", "d000_trip2", "d000_trip3"] and es2.fingerprint == es1.fingerprint

    victim = next(p for p in parts if p.name.startswith("d000_trip2"))
    victim.unlink()                                          # the build died before trip2 was saved
    es3, rep3 = build_eventset(*args, trips=r / "trips.csv", progress=False, task_dir=tasks)
    assert sorted(rep3.reused_trips) == ["d000_trip1", "d000_trip3"] and es3.fingerprint == es1.fingerprint

    log = next((r / "logs").glob("d000_trip3.*"))
    st = log.stat()
    os.utime(log, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))   # a newer log of trip3
    try:
        _, rep4 = build_eventset(*args, trips=r / "trips.csv", progress=False, task_dir=tasks)
    finally:
        os.utime(log, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert sorted(rep4.reused_trips) == ["d000_trip1", "d000_trip2"]


@pytest.mark.slow   # a local Dask cluster
def test_the_build_on_the_dask_engine_is_the_plain_build(small_ds, small_es) -> None:
    r = small_ds.root
    with Engine(backend="dask", n_workers=2, progress=False) as eng:
        es5, _ = build_eventset(r / "logs", r / "annotations.csv", trips=r / "trips.csv", progress=False, engine=eng)
    assert es5.fingerprint == small_es[0].fingerprint
    assert np.array_equal(es5.contexts, small_es[0].contexts)


def test_another_channel_map_is_another_key(small_ds, tmp_path) -> None:
    """Two different channel maps must not share a trip's result (the key holds the map itself)."""
    from copacc.data.ingest.readers_table import identity_map
    r = small_ds.root
    args = (r / "logs", r / "annotations.csv")
    tasks = tmp_path / "trips"
    full = identity_map()
    _, rep1 = build_eventset(*args, channel_map=full, trips=r / "trips.csv", progress=False, task_dir=tasks)
    _, rep2 = build_eventset(*args, channel_map=full, trips=r / "trips.csv", progress=False, task_dir=tasks)
    assert rep1.reused_trips == [] and len(rep2.reused_trips) == 3
    other = identity_map(name="twin-renamed")
    _, rep3 = build_eventset(*args, channel_map=other, trips=r / "trips.csv", progress=False, task_dir=tasks)
    assert rep3.reused_trips == []                      # rebuilt, not the first map's results
    _, rep4 = build_eventset(*args, trips=r / "trips.csv", progress=False, task_dir=tasks)
    assert rep4.reused_trips == []                      # no map is not the full map either


def test_a_trip_name_with_dots_is_reported_whole(small_ds, tmp_path) -> None:
    """The reused trips are the annotations' names, also when a name holds a dot."""
    import shutil

    import pandas as pd
    r = small_ds.root
    logs = tmp_path / "logs"
    logs.mkdir()
    for p in (r / "logs").glob("d000_trip1.*"):
        shutil.copy(p, logs / p.name.replace("d000_trip1", "d000.trip.1"))
    ann = pd.read_csv(r / "annotations.csv")
    ann = ann[ann["trip"] == "d000_trip1"].assign(trip="d000.trip.1")
    tr = pd.read_csv(r / "trips.csv").query("trip == 'd000_trip1'").assign(trip="d000.trip.1")
    tasks = tmp_path / "trips"
    es1, _ = build_eventset(logs, ann, trips=tr, progress=False, task_dir=tasks)
    es2, rep = build_eventset(logs, ann, trips=tr, progress=False, task_dir=tasks)
    assert rep.reused_trips == ["d000.trip.1"] and es2.fingerprint == es1.fingerprint
    assert set(es1.trip) == {"d000.trip.1"}


def test_the_events_keep_the_annotations_trip_order(small_ds, small_es, tmp_path) -> None:
    """Annotations listing trip 3 first give an EventSet with trip 3's events first, keyed or not,
    and on an engine; each event's values are the ones of the default order's build."""
    import pandas as pd
    r = small_ds.root
    ann = pd.read_csv(r / "annotations.csv")
    order = ["d000_trip3", "d000_trip1", "d000_trip2"]
    ann = pd.concat([ann[ann["trip"] == t] for t in order], ignore_index=True)
    plain, _ = build_eventset(r / "logs", ann, trips=r / "trips.csv", progress=False)
    keyed, _ = build_eventset(r / "logs", ann, trips=r / "trips.csv", progress=False, task_dir=tmp_path / "t")
    with Engine(backend="serial", progress=False) as eng:
        mapped, _ = build_eventset(r / "logs", ann, trips=r / "trips.csv", progress=False, engine=eng)
    assert list(dict.fromkeys(plain.trip)) == [t for t in order if t in set(plain.trip)]
    assert plain.trip[0] == "d000_trip3"
    ref = small_es[0]
    ids = list(zip(ref.trip, ref.event))
    for es in (plain, keyed, mapped):
        assert es.fingerprint == plain.fingerprint
        pos = [ids.index(k) for k in zip(es.trip, es.event)]
        assert np.array_equal(es.contexts, ref.contexts[pos])
