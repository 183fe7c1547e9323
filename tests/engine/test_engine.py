"""The engine (copacc.engine): every task gives a value or its error, on a local Dask cluster as in
this process; a dead worker fails its task, not the job, attempted once unless allowed_failures asks for
re-runs; keyed results are computed once, a torn result file is recomputed, a failure is recorded and
retried on the next run."""

from __future__ import annotations

import os

import pytest

from copacc.engine import Engine, TaskStore, config_hash, run_keyed, task_key


def _square_or_fail(x: int) -> int:
    if x == 3:
        raise ValueError("three is refused")
    return x * x


def _die_on(item: tuple[int, str]) -> int:
    """Task ``(x, attempts file)``: x = 2 writes a line to the file, then kills its worker process (as an
    OOM kill does); the others return x + 100."""
    x, attempts = item
    if x == 2:
        with open(attempts, "a") as fh:
            fh.write(f"{os.getpid()}\n")
        os._exit(13)
    return x + 100


def _attempts(path) -> list[str]:
    return path.read_text().split() if path.exists() else []


_CALLS: list[int] = []


def _counted(x: int) -> int:
    _CALLS.append(x)
    return -x


def test_serial_engine_keeps_order_and_records_each_error() -> None:
    with Engine(backend="serial", progress=False) as eng:
        out = eng.map(_square_or_fail, [0, 1, 2, 3, 4], keys=list("abcde"))
    assert [o.key for o in out] == list("abcde")
    assert [o.value for o in out] == [0, 1, 4, None, 16]
    assert [o.ok for o in out] == [True, True, True, False, True]
    assert "ValueError: three is refused" in out[3].error


@pytest.mark.slow   # a local Dask cluster
def test_local_dask_cluster_gives_the_serial_results() -> None:
    items = list(range(8))
    with Engine(backend="serial", progress=False) as eng:
        ref = eng.map(_square_or_fail, items)
    with Engine(backend="dask", n_workers=2, progress=False) as eng:
        assert eng.n_slots == 2
        out = eng.map(_square_or_fail, items)
        pids = eng.client_.run(os.getpid)               # two worker processes, none of them this one
    assert [(o.key, o.value, o.ok) for o in out] == [(o.key, o.value, o.ok) for o in ref]
    assert len(set(pids.values())) == 2 and os.getpid() not in pids.values()


def _trim_env() -> str | None:
    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


@pytest.mark.slow   # two local Dask clusters
def test_local_workers_keep_glibcs_malloc_unless_a_trim_threshold_is_asked(monkeypatch) -> None:
    """Dask's nannies set MALLOC_TRIM_THRESHOLD_=65536 in every worker they spawn (and in this process's
    environment), which made the twin 1.4x and the build 2.7x slower: the engine unsets it, and sets
    the value asked for."""
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    with Engine(backend="dask", n_workers=1, progress=False) as eng:
        assert set(eng.client_.run(_trim_env).values()) == {None}
    assert _trim_env() is None                          # nor left in this process for what it starts next
    with Engine(backend="dask", n_workers=1, progress=False, malloc_trim_threshold=65536) as eng:
        assert set(eng.client_.run(_trim_env).values()) == {"65536"}


@pytest.mark.slow   # a local Dask cluster
def test_a_dead_worker_fails_its_task_and_the_others_finish(tmp_path) -> None:
    """The task that kills its worker is attempted once (engine.allowed_failures: 0, the default): Dask's
    own default (3 re-runs on other workers) would have written four lines."""
    attempts = tmp_path / "attempts.txt"
    with Engine(backend="dask", n_workers=2, progress=False) as eng:
        out = eng.map(_die_on, [(x, str(attempts)) for x in range(4)])
    assert [o.value for o in out if o.ok] == [100, 101, 103]
    assert not out[2].ok and "KilledWorker" in out[2].error
    assert len(_attempts(attempts)) == 1


@pytest.mark.slow   # a local Dask cluster
def test_allowed_failures_re_runs_a_task_whose_worker_died_on_another_worker(tmp_path, caplog) -> None:
    """allowed_failures=1: attempted 1 + 1 times, in two worker processes, then KilledWorker; a client of a
    scheduler started with another value is told so."""
    attempts = tmp_path / "attempts.txt"
    with Engine(backend="dask", n_workers=2, progress=False, allowed_failures=1) as eng:
        out = eng.map(_die_on, [(2, str(attempts)), (5, str(attempts))])
        with caplog.at_level("WARNING", logger="copacc.engine"), \
                Engine(backend="dask", address=eng.cluster_.scheduler_address, progress=False):
            pass
    assert [o.ok for o in out] == [False, True] and "KilledWorker" in out[0].error and out[1].value == 105
    pids = _attempts(attempts)
    assert len(pids) == 2 and len(set(pids)) == 2
    assert "re-runs a task whose worker died 1 time(s)" in caplog.text and "allowed_failures=0" in caplog.text


def test_engine_config_errors_name_the_key() -> None:
    with pytest.raises(ValueError, match="engine.backend"):
        Engine(backend="ray").__enter__()
    with pytest.raises(ValueError, match="engine.n_workers"):
        Engine(n_workers=0).__enter__()
    with pytest.raises(ValueError, match="'engine.allowed_failures': -1, expected an integer >= 0"):
        Engine(allowed_failures=-1).__enter__()
    with pytest.raises(ValueError, match="'engine.malloc_trim_threshold': 'low', expected null"):
        Engine(malloc_trim_threshold="low").__enter__()
    with Engine(backend="serial", progress=False) as eng, pytest.raises(ValueError, match="unique keys"):
        eng.map(_square_or_fail, [1, 2], keys=["a", "a"])


def test_keys_change_with_each_part_of_the_identity() -> None:
    k = task_key("d001", "fp", config_hash({"model": "ridge"}))
    assert k != task_key("d002", "fp", config_hash({"model": "ridge"}))
    assert k != task_key("d001", "fp2", config_hash({"model": "ridge"}))
    assert k != task_key("d001", "fp", config_hash({"model": "gpr"}))
    assert k == task_key("d001", "fp", config_hash({"model": "ridge"}))


def test_keyed_tasks_run_once_failures_are_retried_and_torn_results_recomputed(tmp_path) -> None:
    store = TaskStore(tmp_path / "tasks")
    items = {"d0": 0, "d1": 1, "d2": 3, "d3": 4}                  # d2 fails (3 is refused)
    with Engine(backend="serial", progress=False) as eng:
        r1 = run_keyed(eng, store, _square_or_fail, items, "fp", {"c": 1})
    assert r1.values == {"d0": 0, "d1": 1, "d3": 16} and list(r1.errors) == ["d2"]
    assert r1.computed == ["d0", "d1", "d2", "d3"] and r1.reused == []
    assert "three is refused" in store.error(r1.keys["d2"])
    assert len(store.keys()) == 3

    _CALLS.clear()
    (store.root / f"{r1.keys['d1']}.pkl").write_bytes(b"\x80\x05torn")   # a half-written result
    with Engine(backend="serial", progress=False) as eng:
        r2 = run_keyed(eng, store, _counted, items, "fp", {"c": 1})
    assert sorted(_CALLS) == [1, 3]                    # only the torn d1 and the failed d2 ran again
    assert r2.reused == ["d0", "d3"] and sorted(r2.computed) == ["d1", "d2"]
    assert r2.values == {"d0": 0, "d1": -1, "d2": -3, "d3": 16} and r2.errors == {}
    assert store.error(r1.keys["d2"]) is None          # the success cleared the recorded failure

    _CALLS.clear()
    with Engine(backend="serial", progress=False) as eng:
        r3 = run_keyed(eng, store, _counted, items, "fp", {"c": 2})   # another config: everything again
    assert sorted(_CALLS) == [0, 1, 3, 4] and r3.reused == []


@pytest.mark.slow   # a local Dask cluster
def test_dasks_info_lines_stay_out_of_an_apps_console() -> None:
    """An app that configured logging at INFO (as Hydra does) and then starts the engine: its own
    INFO lines reach the console, Dask's (scheduler, workers, connections) do not."""
    import subprocess
    import sys

    from tests.conftest import ROOT
    code = ("import logging; logging.basicConfig(level=logging.INFO, format='%(name)s|%(levelname)s|%(message)s')\n"
            "from copacc.engine import Engine\n"
            "with Engine(n_workers=1, progress=False) as eng:\n"
            "    print(sorted(o.value for o in eng.map(abs, [-1, -2])))\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "[1, 2]", r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if "|" in ln]
    assert any(ln.startswith("copacc.engine|INFO|engine: local Dask cluster") for ln in lines), r.stderr[-2000:]
    chatty = [ln for ln in lines if ln.startswith("distributed") and ln.split("|")[1] in ("DEBUG", "INFO")]
    assert chatty == [], "\n".join(chatty[:5])
