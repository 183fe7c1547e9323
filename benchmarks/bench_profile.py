"""Profile: where the twin's, the EventSet build's and a warm run's time goes, stage by stage (cProfile).

    python benchmarks/bench_profile.py                   # 2 fleet drivers (446 events), printed
    python benchmarks/bench_profile.py --drivers 4 --readme   # also docs/scale.md block gen:bench-profile

The twin runs in fleet mode (``experiment=fleet``: Parquet logs of the build's channels only, no state
files) with its trip writer made sequential, so that the profile sees all the work (a real run writes
two trips at a time in threads); a first, unprofiled data set compiles or loads the numba kernel.
Then the EventSet is built from those logs in this process. Each stage's figure is the cumulative
time of the function that does it (a stage nested in another is listed under it, so the shares of a
part do not add to 100 %); ``other`` is the rest of the part's wall time. cProfile's own overhead
inflates call-heavy code, so the shares are more trustworthy than the absolute times, which
``benchmarks/bench_datapath.py`` measures without a profiler.

The warm run is ``python -m copacc.cli.train experiment=paper reuse=false`` on cached data (a first
run fills a temporary cache), profiled in a fresh process under ``python -m cProfile``; its ``other``
row is what no stage covers: Python's start-up and the imports, Hydra's composition, the report.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import cProfile
import logging
import os
import pstats
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any
from unittest import mock

from _results import markdown

ROOT = Path(__file__).resolve().parents[1]
_log = logging.getLogger("bench_profile")

#: (part, stage, module, function name (a method's own name), what it does)
STAGES = (
    ("twin", "simulate the episodes", "copacc.data.twin.simulate", "simulate_batch", "all episodes of the drivers' trips"),
    ("twin", "  of which the step loop", "copacc.data.twin.kernel", "run_episodes", "the numba kernel: every step"),
    ("twin", "  of which noise draws", "copacc.data.twin.simulate", "_episode_noise", "per-step noise streams"),
    ("twin", "assemble the trip", "copacc.data.twin.trip", "assemble_trip", "episodes + cruise between them + road, 100 Hz"),
    ("twin", "  of which episode state", "copacc.data.twin.simulate", "episode_state", "derived channels (interpolation)"),
    ("twin", "  of which road curvature", "copacc.data.twin.road", "apply_curvature", "lateral channels from the map"),
    ("twin", "log the trip", "copacc.data.twin.logger", "log_trip", "message groups: jittered times, noise, quantising"),
    ("twin", "write the Parquet log", "copacc.data.twin.logger", "write_parquet", "integer counts, delta encoding, zstd"),
    ("build", "read the logs", "copacc.data.build", "read_log", "the build's channels of each trip"),
    ("build", "synchronise", "copacc.data.ingest.sync", "synchronise", "the events' windows on a 50 Hz grid"),
    ("build", "events", "copacc.data.build", "events_from_frame", "modes, features, profiles of a trip's events"),
    ("build", "  of which context features", "copacc.data.features", "context_features", "the 11 context features"),
    ("build", "  of which mode", "copacc.data.events", "classify_mode", "the event's mode from the ACC state"),
    ("warm run", "load the cached EventSet", "copacc.run.data", "get_eventset", "the data set and EventSet from the cache"),
    ("warm run", "start / end the MLflow run", "copacc.tracking.runs", "start_run", "the store, the run, its tags"),
    ("warm run", "log the dataset", "copacc.tracking.runs", "log_dataset", "the EventSet table as an MLflow dataset"),
    ("warm run", "the protocol", "copacc.evaluate.protocol", "run_protocol", "the paper's split: fit, predict, score"),
    ("warm run", "  of which the hybrid's fit", "copacc.zoo.pipeline", "_fit", "clustering, K, classifier, decoder"),
    ("warm run", "  of which the CNN decoder", "copacc.zoo.cnn_decoder", "_fit", "the residual decoder's training (torch)"),
    ("warm run", "  of which the nested classifier CV", "copacc.evaluate.protocol", "_nested_classifier_cv",
     "the classifier's 5-fold CV in the training part"),
    ("warm run", "figures", "copacc.run.train", "_figures", "7 matplotlib figures, logged"),
    ("warm run", "tables", "copacc.tracking.artifacts", "log_table", "predictions, profiles, folds, SHAP"),
    ("warm run", "log the model and reload it", "copacc.run.train", "_log_model_checked",
     "MLflow pyfunc model, reloaded and checked"),
)
#: the warm run profiled: the paper's run on cached data (``make run`` once the cache is filled)
WARM = ("experiment=paper", "reuse=false", "progress=false")


class _Sequential:
    """A stand-in for ThreadPoolExecutor that runs the tasks in this thread (cProfile sees one thread)."""

    def __init__(self, max_workers: int | None = None) -> None:
        self.max_workers = max_workers

    def __enter__(self) -> _Sequential:
        return self

    def __exit__(self, *exc: Any) -> None:
        return None

    def map(self, fn: Any, *iterables: Any) -> list[Any]:
        return list(map(fn, *iterables))


def profiled(fn: Any, timer: Any = None) -> tuple[Any, float, pstats.Stats]:
    """``fn()`` under cProfile (``timer``: a clock of integer seconds, default the profiler's own); (value, wall s, stats)."""
    prof = cProfile.Profile() if timer is None else cProfile.Profile(timer, 1.0)   # integer ticks of 1 s
    t = time.perf_counter()
    prof.enable()
    try:
        out = fn()
    finally:
        prof.disable()
    return out, time.perf_counter() - t, pstats.Stats(prof)


def cumulative(stats: pstats.Stats, module: str, name: str) -> float:
    """Cumulative seconds of the function ``name`` of ``module`` (its file); a LookupError if the profile
    never saw it (a renamed function must not read as a stage that took no time)."""
    suffix = module.replace(".", "/") + ".py"
    hits = [v[3] for (f, _, fn), v in stats.stats.items() if fn == name and f.replace("\\", "/").endswith(suffix)]
    if not hits:
        raise LookupError(f"the profile has no call of {name} of {module} (renamed? update STAGES)")
    return sum(hits)


def fleet_config(drivers: int) -> Any:
    """The twin config of ``experiment=fleet`` with ``drivers`` drivers."""
    from hydra import compose, initialize_config_dir

    from copacc.paths import CONF_DIR
    from copacc.run.data import build_twin_config
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return build_twin_config(compose(config_name="fleet", overrides=["experiment=fleet",
                                                                          f"twin.n_drivers={drivers}"]))


def profile(drivers: int, workdir: Path) -> tuple[list[dict[str, Any]], int]:
    """Profile the twin and the build of a ``drivers``-driver fleet; (rows, events)."""
    from copacc.data.build import build_eventset
    from copacc.data.twin.dataset import simulate_dataset
    cfg = fleet_config(drivers)
    simulate_dataset(fleet_config(1), 99, workdir / "warm", n_jobs=1, progress=False)   # numba: compile / load
    # the trip writer's pool, looked up at call time: one thread, so that cProfile sees its work
    with mock.patch.object(concurrent.futures, "ThreadPoolExecutor", _Sequential):
        ds, twin_s, twin = profiled(lambda: simulate_dataset(cfg, 0, workdir / "fleet", n_jobs=1, progress=False))
    out = workdir / "fleet"
    (es, _), build_s, build = profiled(lambda: build_eventset(out / "logs", out / "annotations.csv",
                                                               trips=out / "trips.csv", progress=False))
    n = len(ds.events)
    walls, stats = {"twin": twin_s, "build": build_s}, {"twin": twin, "build": build}
    rows = []
    for part in walls:
        top = 0.0
        for p, stage, module, name, what in STAGES:
            if p != part:
                continue
            s = cumulative(stats[part], module, name)
            if not stage.startswith(" "):
                top += s
            rows.append(_row(part, stage, s, walls[part], n, what))
        rows.append(_row(part, "other", max(walls[part] - top, 0.0), walls[part], n, "the rest (hashing, tables, I/O)"))
        rows.append(_row(part, "total", walls[part], walls[part], n, f"{n} events, {es.n} built" if part == "build"
                         else f"{n} events, {drivers} driver(s)"))
    return rows, n


def warm_run(workdir: Path) -> tuple[list[dict[str, Any]], float]:
    """Profile ``python -m copacc.cli.train experiment=paper reuse=false`` on cached data, in a fresh
    process (a first, unprofiled run fills the cache); (rows, wall time of the process)."""
    import sys
    env = {**os.environ, "COPACC_MLRUNS": str(workdir / "mlruns")}
    args = [*WARM, f"cache_dir={workdir / 'cache'}", f"hydra.run.dir={workdir / 'run'}"]
    _run([sys.executable, "-m", "copacc.cli.train", *args], env)                    # fills the cache
    prof = workdir / "warm.prof"
    t = time.perf_counter()
    _run([sys.executable, "-m", "cProfile", "-o", str(prof), "-m", "copacc.cli.train", *args], env)
    wall = time.perf_counter() - t
    stats = pstats.Stats(str(prof))
    rows, top = [], 0.0
    for p, stage, module, name, what in STAGES:
        if p == "warm run":
            s = cumulative(stats, module, name)
            top += 0.0 if stage.startswith(" ") else s
            rows.append(_row(p, stage, s, wall, None, what))
    rows.append(_row("warm run", "other", max(wall - top, 0.0), wall, None,
                     "Python start-up, imports (torch, sklearn, mlflow, …), Hydra, the report"))
    rows.append(_row("warm run", "total", wall, wall, None, "the process, profiled"))
    return rows, wall


def _run(cmd: list[str], env: dict[str, str]) -> None:
    import subprocess
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} exited with {r.returncode}:\n{r.stderr[-3000:]}")


def _row(part: str, stage: str, s: float, wall: float, n: int | None, what: str) -> dict[str, Any]:
    return {"part": part, "stage": stage, "s": f"{s:.2f}", "ms/event": "" if n is None else f"{1e3 * s / n:.2f}",
            "share": f"{100 * s / wall:.0f} %", "what": what}


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--drivers", type=int, default=2, help="fleet drivers (223 events each)")
    ap.add_argument("--readme", action="store_true", help="write docs/scale.md's gen:bench-profile block")
    ap.add_argument("--no-warm", action="store_true", help="skip the warm run's profile")
    args = ap.parse_args(argv)
    if args.drivers < 1:
        ap.error(f"--drivers {args.drivers}: expected an integer >= 1")
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    logging.getLogger("copacc").setLevel(logging.ERROR)
    workdir = Path(tempfile.mkdtemp(prefix="copacc-profile-"))
    try:
        rows, n = profile(args.drivers, workdir)
        if not args.no_warm:
            rows += warm_run(workdir)[0]
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    load = os.getloadavg()[0]
    table = markdown(rows)
    print(table)
    if args.readme:
        from copacc.report.blocks import write_block
        flags = f"--drivers {args.drivers}" + (" --no-warm" if args.no_warm else "")
        warm = "" if args.no_warm else (f"; the warm run: `python -m copacc.cli.train {' '.join(WARM)}` on cached "
                                        f"data under `python -m cProfile`")
        body = (f"Profiled by `python benchmarks/bench_profile.py {flags} --readme` on {time.strftime('%Y-%m-%d')} "
                f"({os.cpu_count()} cores, load {load:.2f} at the end; cProfile, one process, the trip writer "
                f"sequential; the twin in fleet mode{warm}):\n\n{table}")
        write_block(ROOT / "docs" / "scale.md", "bench-profile", body)
    return rows


if __name__ == "__main__":
    main()
