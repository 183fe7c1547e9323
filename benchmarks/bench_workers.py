"""Benchmark: what the workers' malloc setting costs — the fleet twin and its build, wall and CPU time.

    python benchmarks/bench_workers.py                    # ~2,000 events (9 drivers), four variants
    python benchmarks/bench_workers.py --events 2000 --readme   # also rewrite docs/scale.md block gen:bench-workers

Dask's nannies start every worker with ``MALLOC_TRIM_THRESHOLD_=65536``; setting that variable also fixes
glibc's mmap threshold at 128 kB, so every larger NumPy temporary is mapped, unmapped and faulted in anew.
The same fleet (the twin in fleet mode, ``bench_fleet.twin_config``) is simulated and built four ways, each
in a fresh interpreter so that glibc reads the environment it is given:

* ``one process``: simulate and build in one process, glibc's defaults;
* ``one process, trim 65536``: the same with ``MALLOC_TRIM_THRESHOLD_=65536`` (what a Dask worker gets);
* ``dask, malloc_trim_threshold=null``: a local cluster of ``--workers`` workers as copacc starts it
  (``conf/engine/local.yaml``: the workers keep glibc's defaults);
* ``dask, malloc_trim_threshold=65536``: the same cluster with Dask's own setting.

Every variant has ``OMP_NUM_THREADS`` = ``MKL_NUM_THREADS`` = ``OPENBLAS_NUM_THREADS`` = 1 (what Dask gives its
workers too). Per stage: wall time and CPU time (user + system of the process and all its children, the
workers included, over the stage), and ``CPU ms/event``. A 3-event twin simulated first, untimed, puts the
compiled kernel in numba's cache. The EventSets' fingerprints must agree (the
benchmark fails otherwise). Rows are appended to ``benchmarks/results/workers.csv``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from _results import append_rows, markdown

ROOT = Path(__file__).resolve().parents[1]
_log = logging.getLogger("bench_workers")

#: variant -> (backend, MALLOC_TRIM_THRESHOLD_ of the process or None, engine.malloc_trim_threshold)
VARIANTS: dict[str, tuple[str, str | None, int | None]] = {
    "one process": ("serial", None, None),
    "one process, trim 65536": ("serial", "65536", None),
    "dask, malloc_trim_threshold=null": ("dask", None, None),
    "dask, malloc_trim_threshold=65536": ("dask", None, 65536),
}
THREAD_ENV = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


def cpu_s() -> float:
    """User + system CPU seconds of this process and its living children (Dask's worker processes)."""
    import psutil
    me = psutil.Process()
    t = me.cpu_times()
    total = t.user + t.system
    for c in me.children(recursive=True):
        try:
            ct = c.cpu_times()
        except psutil.Error:          # a process that just ended
            continue
        total += ct.user + ct.system
    return total


def one_variant(name: str, events: int, workers: int, seed: int, workdir: Path) -> dict[str, Any]:
    """Simulate and build the fleet the way ``name`` says (in this process: its environment is set by
    the caller); the stages' wall and CPU seconds and the EventSet's fingerprint."""
    from bench_fleet import twin_config

    from copacc.data.build import build_eventset
    from copacc.data.twin.dataset import simulate_dataset
    from copacc.engine.engine import Engine
    backend, _, trim = VARIANTS[name]
    cfg = twin_config(events)
    out: dict[str, Any] = {"variant": name}
    with Engine(backend=backend, n_workers=workers, threads_per_worker=1, progress=False,
                malloc_trim_threshold=trim) as eng:
        engine = None if backend == "serial" else eng
        c, t = cpu_s(), time.perf_counter()
        ds = simulate_dataset(cfg, seed, workdir, n_jobs=1, progress=False, engine=engine)
        out.update(simulate_wall_s=time.perf_counter() - t, simulate_cpu_s=cpu_s() - c, n_events=len(ds.events))
        c, t = cpu_s(), time.perf_counter()
        es, _ = build_eventset(workdir / "logs", workdir / "annotations.csv", trips=workdir / "trips.csv",
                               progress=False, engine=engine)
        out.update(build_wall_s=time.perf_counter() - t, build_cpu_s=cpu_s() - c, kept=es.n,
                   fingerprint=es.fingerprint)
    return out


def warm_up(seed: int) -> None:
    """Simulate a 3-event twin here, untimed, so that numba's compile of the twin's kernel lands in its
    on-disk cache before the first variant: every child then loads it the same way."""
    from bench_fleet import twin_config

    from copacc.data.twin.dataset import simulate_dataset
    with tempfile.TemporaryDirectory(prefix="bench-workers-warm-") as tmp:
        simulate_dataset(twin_config(3), seed, Path(tmp), n_jobs=1, progress=False)


def run_in_child(name: str, args: argparse.Namespace) -> dict[str, Any]:
    """Run one variant in a fresh interpreter with its environment; its result (a JSON line)."""
    env = {k: v for k, v in os.environ.items() if k != "MALLOC_TRIM_THRESHOLD_"} | THREAD_ENV
    if VARIANTS[name][1] is not None:
        env["MALLOC_TRIM_THRESHOLD_"] = VARIANTS[name][1]
    with tempfile.TemporaryDirectory(prefix="bench-workers-") as tmp:
        cmd = [sys.executable, __file__, "--child", name, "--events", str(args.events), "--workers",
               str(args.workers), "--seed", str(args.seed), "--workdir", tmp]
        _log.info("%s ...", name)
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if done.returncode:
        raise RuntimeError(f"variant {name!r} failed (exit {done.returncode}):\n{done.stderr[-3000:]}")
    res = json.loads(done.stdout.strip().splitlines()[-1])
    _log.info("%s: simulate %.1f s (%.1f CPU-s), build %.1f s (%.1f CPU-s)", name, res["simulate_wall_s"],
              res["simulate_cpu_s"], res["build_wall_s"], res["build_cpu_s"])
    return res


def table_rows(results: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (variant, stage): wall, CPU and CPU per event, rounded for the page."""
    rows = []
    for r in results:
        for stage in ("simulate", "build"):
            rows.append({"variant": r["variant"], "stage": stage, "n_events": r["n_events"],
                         "wall_s": round(r[f"{stage}_wall_s"], 1), "cpu_s": round(r[f"{stage}_cpu_s"], 1),
                         "cpu_ms_per_event": round(1e3 * r[f"{stage}_cpu_s"] / r["n_events"], 2)})
    return rows


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--events", type=int, default=2000, help="fleet size in events (223 per driver)")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the local Dask cluster")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--readme", action="store_true", help="rewrite docs/scale.md's gen:bench-workers block")
    ap.add_argument("--no-csv", action="store_true", help="do not append to benchmarks/results/")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--workdir", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        logging.basicConfig(level=logging.ERROR)
        print(json.dumps(one_variant(args.child, args.events, args.workers, args.seed, Path(args.workdir))))
        return []
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    warm_up(args.seed)
    load = os.getloadavg()[0]
    results = [run_in_child(v, args) for v in args.variants]
    if len({r["fingerprint"] for r in results}) != 1:
        raise RuntimeError("the variants built different EventSets: "
                           + ", ".join(f"{r['variant']}: {r['fingerprint']}" for r in results))
    rows = table_rows(results)
    stamp = time.strftime("%Y-%m-%d")
    if not args.no_csv:
        append_rows("workers", [{"date": stamp, **r} for r in rows])
    table = markdown(rows)
    print(table)
    if args.readme:
        cmd = " ".join(["python benchmarks/bench_workers.py", *(sys.argv[1:] if argv is None else argv)])
        body = (f"Measured by `{cmd}` ({stamp}, this {os.cpu_count()}-core machine, load average {load:.1f} "
                f"at the start; every variant a fresh interpreter, BLAS and OpenMP on one thread; the same "
                f"EventSet, {results[0]['kept']:,} events kept, from every variant). `cpu_s`: user + system "
                f"time of the process and its Dask workers during the stage.\n\n" + table)
        from copacc.report.blocks import write_block
        write_block(ROOT / "docs" / "scale.md", "bench-workers", body)
    return rows


if __name__ == "__main__":
    main()
