"""benchmarks/bench_workers.py: its variants, the environment each child gets and its table — never
timings (the children are not run here: each simulates a fleet)."""

from __future__ import annotations

import argparse
import json
import subprocess

import pytest

from tests.helpers import benchmark_module


@pytest.fixture(scope="module")
def bw():
    with benchmark_module("bench_workers") as module:
        yield module


def test_the_variants_cover_both_backends_with_and_without_the_trim_threshold(bw) -> None:
    v = bw.VARIANTS
    assert {(b, env is not None or trim is not None) for b, env, trim in v.values()} == \
        {("serial", False), ("serial", True), ("dask", False), ("dask", True)}
    assert all(env is None for b, env, _ in v.values() if b == "dask")      # the engine sets the workers' own


def test_each_child_gets_the_variable_only_when_its_variant_asks(bw, monkeypatch, tmp_path) -> None:
    seen = {}

    def fake_run(cmd, env, **kw):
        name = cmd[cmd.index("--child") + 1]
        seen[name] = env
        res = {"variant": name, "n_events": 10, "kept": 9, "fingerprint": "f", **{
            f"{s}_{k}": 1.0 for s in ("simulate", "build") for k in ("wall_s", "cpu_s")}}
        return subprocess.CompletedProcess(cmd, 0, stdout="noise\n" + json.dumps(res) + "\n", stderr="")

    monkeypatch.setattr(bw.subprocess, "run", fake_run)
    monkeypatch.setenv("MALLOC_TRIM_THRESHOLD_", "1")          # the caller's own setting never leaks in
    args = argparse.Namespace(events=10, workers=2, seed=0)
    results = [bw.run_in_child(v, args) for v in bw.VARIANTS]
    assert [r["variant"] for r in results] == list(bw.VARIANTS)
    assert seen["one process, trim 65536"]["MALLOC_TRIM_THRESHOLD_"] == "65536"
    for name in ("one process", "dask, malloc_trim_threshold=null", "dask, malloc_trim_threshold=65536"):
        assert "MALLOC_TRIM_THRESHOLD_" not in seen[name], name
    assert all(e["OMP_NUM_THREADS"] == "1" for e in seen.values())


def test_a_failed_child_is_an_error_with_its_stderr(bw, monkeypatch) -> None:
    monkeypatch.setattr(bw.subprocess, "run", lambda cmd, **kw: subprocess.CompletedProcess(cmd, 3, "", "boom"))
    with pytest.raises(RuntimeError, match="'one process' failed .exit 3.:\nboom"):
        bw.run_in_child("one process", argparse.Namespace(events=10, workers=2, seed=0))


def test_the_table_has_a_row_per_variant_and_stage_with_cpu_per_event(bw) -> None:
    r = {"variant": "one process", "n_events": 200, "simulate_wall_s": 2.04, "simulate_cpu_s": 2.5,
         "build_wall_s": 0.5, "build_cpu_s": 0.44}
    rows = bw.table_rows([r])
    assert [(x["stage"], x["cpu_s"], x["cpu_ms_per_event"]) for x in rows] == [("simulate", 2.5, 12.5),
                                                                                ("build", 0.4, 2.2)]
