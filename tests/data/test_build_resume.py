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
