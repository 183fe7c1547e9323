"""benchmarks/bench_profile.py: the stage lookup reads cumulative times and refuses a function the
profile never saw (a renamed stage must fail, not print 0 s); every stage names a function that exists."""

from __future__ import annotations

import importlib

import pytest

from tests.helpers import benchmark_module


@pytest.fixture(scope="module")
def bp():
    with benchmark_module("bench_profile") as module:
        yield module


#: a fake clock for the profiler (integer ticks of 1 s): only _inner advances it, one tick a call
CLOCK = [0]


def _inner() -> None:
    CLOCK[0] += 1


def _outer() -> None:
    _inner()
    _inner()


def test_cumulative_is_the_time_of_the_function_and_its_callees(bp) -> None:
    _, _, stats = bp.profiled(_outer, timer=lambda: CLOCK[0])
    assert bp.cumulative(stats, "tests.test_bench_profile", "_inner") == 2.0        # both calls
    assert bp.cumulative(stats, "tests.test_bench_profile", "_outer") == 2.0        # its callees' time
    with pytest.raises(LookupError, match="no call of _nowhere of tests.test_bench_profile"):
        bp.cumulative(stats, "tests.test_bench_profile", "_nowhere")


def test_every_stage_names_a_function_of_its_module(bp) -> None:
    import inspect
    for _, stage, module, name, _ in bp.STAGES:
        mod = importlib.import_module(module)
        found = [obj for obj in (mod, *(c for _, c in inspect.getmembers(mod, inspect.isclass)
                                       if c.__module__ == module)) if callable(getattr(obj, name, None))]
        assert found, f"stage {stage!r}: {module} has no function or method {name}"
