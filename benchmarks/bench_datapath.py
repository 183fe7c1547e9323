"""Benchmark: the data path at a base commit and at HEAD, side by side in one run.

    python benchmarks/bench_datapath.py                       # base ece253f (before issue 28) against HEAD
    python benchmarks/bench_datapath.py --fleet-drivers 10 --readme

Each revision is checked out into a temporary worktree with its own editable install over the project
venv's locked packages (:mod:`_revisions`), then measured in fresh processes, one after the other:

* **twin**: the default data set (223 events; Parquet, MDF4, the noise-free state), ``n_jobs=2``: wall
  time per event and MB per event on disk;
* **build**: the EventSet of those logs, in one process: wall time per event;
* **fleet**: ``experiment=fleet`` with ``twin.n_drivers=--fleet-drivers`` (each revision's own fleet
  settings: HEAD logs only the build's channels), simulated with ``n_jobs=2`` and built serially: wall
  time per event of both, MB per event;
* **warm run**: ``python -m copacc.cli.train experiment=paper reuse=false`` with the twin and the
  EventSet already cached (a first run fills the cache), the median of ``--warm-runs`` runs.

Each revision compiles its numba kernels before the timed runs (an empty cache is a first-run cost,
not the data path's). Prints the table, appends to ``benchmarks/results/datapath.csv`` and, with
``--readme``, writes the README block ``gen:bench-datapath``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _results import append_rows, markdown
from _revisions import checkout, clean_env, git

ROOT = Path(__file__).resolve().parents[1]
_log = logging.getLogger("bench_datapath")

#: run inside a revision's venv: simulate and build, print one JSON line
_DATA = """
import json, sys, time
from pathlib import Path
from hydra import compose, initialize_config_dir
from copacc.data.build import build_eventset
from copacc.data.twin.config import TwinConfig
from copacc.data.twin.dataset import simulate_dataset
from copacc.paths import CONF_DIR
from copacc.run.data import build_twin_config
out, which, drivers = Path(sys.argv[1]), sys.argv[2], int(sys.argv[3])
if which == "fleet":
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = build_twin_config(compose(config_name="fleet", overrides=["experiment=fleet", f"twin.n_drivers={drivers}"]))
else:
    cfg = TwinConfig()
t = time.perf_counter()
ds = simulate_dataset(cfg, 0, out, n_jobs=2, progress=False)
sim = time.perf_counter() - t
size = sum(f.stat().st_size for f in out.rglob("*") if f.is_file())
t = time.perf_counter()
es, _ = build_eventset(out / "logs", out / "annotations.csv", trips=out / "trips.csv", progress=False)
build = time.perf_counter() - t
print(json.dumps({"events": len(ds.events), "sim_s": sim, "build_s": build, "mb": size / 1e6, "built": es.n}))
"""


def _data(py: Path, tree: Path, scratch: Path, which: str, drivers: int, env: dict[str, str]) -> dict[str, float]:
    out = scratch / f"data-{which}-{tree.name}"
    r = subprocess.run([str(py), "-c", _DATA, str(out), which, str(drivers)], cwd=tree, env=env, capture_output=True,
                       text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{tree.name} {which}: {r.stderr[-3000:]}")
    shutil.rmtree(out, ignore_errors=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def _warm(py: Path, tree: Path, scratch: Path, runs: int, env: dict[str, str]) -> float:
    cache, store = scratch / f"cache-{tree.name}", scratch / f"mlruns-{tree.name}"
    cmd = [str(py), "-m", "copacc.cli.train", "experiment=paper", "reuse=false", "progress=false",
           f"cache_dir={cache}", f"hydra.run.dir={scratch / ('run-' + tree.name)}"]
    env = {**env, "COPACC_MLRUNS": str(store)}
    subprocess.run(cmd, cwd=tree, env=env, capture_output=True, check=True)        # fills the cache
    times = []
    for _ in range(runs):
        t = time.perf_counter()
        subprocess.run(cmd, cwd=tree, env=env, capture_output=True, check=True)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def measure(rev: str, scratch: Path, drivers: int, warm_runs: int) -> dict[str, object]:
    with checkout(rev, scratch) as (tree, py):
        env = clean_env(NUMBA_CACHE_DIR=str(scratch / f"numba-{rev}"))
        subprocess.run([str(py), "-c", "from copacc.data.twin.config import TwinConfig, TripConfig, LoggerConfig;"
                        "from copacc.data.twin.dataset import simulate_dataset; import tempfile, pathlib;"
                        "simulate_dataset(TwinConfig(trips={'a': TripConfig('manual', 1)}, logger=LoggerConfig("
                        "formats=['parquet'])), 0, pathlib.Path(tempfile.mkdtemp()), progress=False)"],
                       cwd=tree, env=env, check=True, capture_output=True)                # numba: compile once
        _log.info("%s: twin + build", rev)
        d = _data(py, tree, scratch, "default", 1, env)
        _log.info("%s: fleet of %d drivers", rev, drivers)
        f = _data(py, tree, scratch, "fleet", drivers, env)
        _log.info("%s: warm runs", rev)
        w = _warm(py, tree, scratch, warm_runs, env)
    n, m = d["events"], f["events"]
    return {"revision": rev, "commit": git("rev-parse", "--short", rev),
            "twin ms/event": round(1e3 * d["sim_s"] / n, 1), "twin MB/event": round(d["mb"] / n, 3),
            "build ms/event": round(1e3 * d["build_s"] / n, 1),
            f"fleet ({m} events) twin ms/event": round(1e3 * f["sim_s"] / m, 1),
            "fleet build ms/event": round(1e3 * f["build_s"] / m, 1), "fleet MB/event": round(f["mb"] / m, 3),
            "warm run s": round(w, 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default="ece253f")
    ap.add_argument("--head", default="HEAD")
    ap.add_argument("--fleet-drivers", type=int, default=10)
    ap.add_argument("--warm-runs", type=int, default=3)
    ap.add_argument("--readme", action="store_true", help="write the gen:bench-datapath block of README.md")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    scratch = Path(tempfile.mkdtemp(prefix="copacc-bench-datapath-"))
    try:
        rows = [measure(rev, scratch, args.fleet_drivers, args.warm_runs) for rev in (args.base, args.head)]
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    load = os.getloadavg()[0]
    append_rows("datapath", [{**r, "cpu": os.cpu_count(), "load": round(load, 2), "date": time.strftime("%Y-%m-%d")}
                             for r in rows])
    table = markdown(rows)
    print(table)
    if args.readme:
        sys.path.insert(0, str(ROOT))
        from copacc.report.blocks import write_block
        body = (f"Measured by `python benchmarks/bench_datapath.py --base {args.base} --head {args.head} "
                f"--fleet-drivers {args.fleet_drivers} --warm-runs {args.warm_runs} --readme` on {time.strftime('%Y-%m-%d')} "
                f"({os.cpu_count()} cores, load {load:.2f} at the end; twin and fleet simulated with 2 workers, "
                f"builds in one process):\n\n{table}")
        write_block(ROOT / "README.md", "bench-datapath", body)


if __name__ == "__main__":
    main()
