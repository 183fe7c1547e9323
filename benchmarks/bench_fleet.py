"""Benchmark: cost against fleet size — twin simulation, EventSet build, the pooled model's fit.

    python benchmarks/bench_fleet.py --quick                       # smoke run, seconds
    python benchmarks/bench_fleet.py --sizes 1e3 1e4 1e5 1e6       # simulated up to --simulate-max, then resampled
    python benchmarks/bench_fleet.py --sizes 1e3 1e4 1e5 1e6 --readme   # also rewrite docs/scale.md block gen:bench-fleet

For each size N (events):

* N <= ``--simulate-max``: a twin fleet of about N events is **simulated** (``ceil(N / 223)`` drivers,
  the default trips' event counts scaled to reach N; Parquet only, no truth state) and its EventSet
  **built**, each stage once in this process (``serial``) and once on a local Dask cluster of
  ``--workers`` worker processes (``dask``, :class:`copacc.engine.Engine`; the cluster's start-up is
  not counted). The fit stages then run on that EventSet's events (all modes pooled): ``data = simulated``.
* N > ``--simulate-max``: simulating is too slow here (~8 ms per event serially), so the fit stages
  run on N events **resampled** with replacement from the largest simulated EventSet, with a small
  jitter (profiles + 0.02 m/s² Gaussian noise per point, contexts + 2 % of each feature's standard
  deviation): ``data = resampled``.

Fit stages (in this process, BLAS and OpenMP limited to ``--threads`` threads, default 1: on a busy
2-core machine OpenMP's spinning threads make small hist-gradient-boosting fits many times slower):

* ``cluster ward``: plain Ward (:class:`~copacc.zoo.clustering.AgglomerativeClusterer`), skipped with
  the reason when its condensed distance matrix, 8 N (N - 1) / 2 bytes, exceeds ``--ward-max-gb``;
* ``cluster minibatch_ward``: :class:`~copacc.zoo.scalable_ward.MiniBatchWardClusterer` (its config
  ``conf/model/clusterer/minibatch_ward.yaml``); where Ward ran too, ``ari_vs_ward`` is the adjusted
  Rand index of its labels against Ward's and ``ess_vs_ward`` the ratio of its within-cluster sum of
  squares (Ward's objective) to Ward's — where Ward's own cut is fragile (near-tied top merges) the
  ARI can be low while the objective is as good;
* ``k_selection exact``: the paper's silhouette-stability rule over K = 2..8 with the minibatch_ward
  clusterer, up to ``--kselect-max`` events (the exact silhouette is O(N²) time: skipped above);
* ``k_selection``: the same rule with the silhouettes scored on ``--kselect-sample`` events drawn
  once (``sample_size`` of :class:`~copacc.zoo.k_selection.SilhouetteStability`; every K is still
  clustered on all N), at every size; where the exact one ran too, its note gives the exact K and the
  largest difference between the two silhouette curves;
* ``hybrid fit``: the pooled :class:`~copacc.zoo.pipeline.HybridProfilePredictor` — minibatch_ward,
  K fixed at ``--k`` (the K selection is the stage above), the ``hist_gradient_boosting`` classifier
  and the ``ridge`` decoder (the paper's random forest and CNN do not scale to 10⁶ events here).

Per row: wall time, the peak resident memory of this process and its children (the Dask workers)
during the stage and its increase over the stage's start (sampled every 20 ms with psutil). Per stage
and backend: the growth exponent, the least-squares slope of log(wall) against log(N). Rows are
appended to ``benchmarks/results/fleet.csv`` (``--quick`` to ``fleet_quick.csv``); the table is
printed and, with ``--readme``, written into docs/scale.md's ``gen:bench-fleet`` block.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import shutil
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
from _results import append_rows, markdown

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf" / "model"
_log = logging.getLogger("bench_fleet")

#: events per driver of the default twin (3 trips: 55 forced_acc + 88 manual + 80 shared)
EVENTS_PER_DRIVER = 223
#: the printed / CSV columns, in order
COLUMNS = ("stage", "backend", "data", "n_events", "wall_s", "peak_rss_mb", "delta_rss_mb", "exponent",
           "ari_vs_ward", "ess_vs_ward", "note")
STAGES = ("simulate", "build", "cluster ward", "cluster minibatch_ward", "k_selection exact", "k_selection",
          "hybrid fit")


# --- measuring ------------------------------------------------------------------------------------
class _PeakRss:
    """Samples the resident set size of this process and all its children every ``interval_s``."""

    def __init__(self, interval_s: float = 0.02) -> None:
        import psutil
        self._proc = psutil.Process()
        self.interval_s = interval_s
        self.start_mb = self.peak_mb = self._rss_mb()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _rss_mb(self) -> float:
        import psutil
        total = self._proc.memory_info().rss
        for c in self._proc.children(recursive=True):
            try:
                total += c.memory_info().rss
            except psutil.Error:            # a worker that just ended
                pass
        return total / 2**20

    def _run(self) -> None:
        while not self._stop.wait(self.interval_s):
            self.peak_mb = max(self.peak_mb, self._rss_mb())

    def __enter__(self) -> _PeakRss:
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()
        self.peak_mb = max(self.peak_mb, self._rss_mb())


@contextmanager
def measured(rows: list[dict[str, Any]], stage: str, backend: str, data: str, n_events: int,
             **extra: Any) -> Iterator[dict[str, Any]]:
    """Time and sample the memory of the ``with`` body; append its row to ``rows`` (the body may add
    ``note`` to the yielded dict). A stage whose body raises an ``Exception`` is recorded as failed
    (``wall_s`` empty, the error in ``note``) and the run goes on."""
    row: dict[str, Any] = {"stage": stage, "backend": backend, "data": data, "n_events": int(n_events), **extra}
    _log.info("%s (%s, %s, N = %d) ...", stage, backend, data, n_events)
    with _PeakRss() as mem:
        t = time.perf_counter()
        try:
            yield row
        except Exception as err:  # noqa: BLE001 - a failed stage is a result of the benchmark
            _log.error("%s (N = %d) failed: %s: %s", stage, n_events, type(err).__name__, err)
            row.update(wall_s=None, note=f"failed: {type(err).__name__}: {str(err)[:160]}")
        wall = time.perf_counter() - t
    if "wall_s" not in row:
        row.update(wall_s=round(wall, 3))
        _log.info("%s (%s, N = %d): %.2f s, peak RSS %.0f MB", stage, backend, row["n_events"], wall, mem.peak_mb)
    row.update(peak_rss_mb=round(mem.peak_mb), delta_rss_mb=round(mem.peak_mb - mem.start_mb))
    rows.append(row)


def skipped(rows: list[dict[str, Any]], stage: str, backend: str, data: str, n_events: int, why: str,
            **extra: Any) -> None:
    """Append the row of a stage not run, with the reason."""
    _log.info("%s (N = %d) skipped: %s", stage, n_events, why)
    rows.append({"stage": stage, "backend": backend, "data": data, "n_events": int(n_events), "wall_s": None,
                 "peak_rss_mb": None, "delta_rss_mb": None, "note": f"skipped: {why}", **extra})


def growth_exponent(n: list[float], wall: list[float]) -> float:
    """Least-squares slope of log(wall) against log(n); nan with fewer than 2 distinct sizes.

    >>> round(growth_exponent([1e3, 1e4, 1e5], [1.0, 10.0, 100.0]), 6)
    1.0
    """
    x, y = np.log(np.asarray(n, float)), np.log(np.asarray(wall, float))
    if len(np.unique(x)) < 2:
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])


def add_exponents(rows: list[dict[str, Any]], n_min: float = 0.0) -> None:
    """Set ``exponent`` on every row: the growth exponent of its (stage, backend) over the rows that ran
    with at least ``n_min`` events."""
    for key in {(r["stage"], r["backend"]) for r in rows}:
        group = [r for r in rows if (r["stage"], r["backend"]) == key]
        ran = [r for r in group if r.get("wall_s") and r["n_events"] >= n_min]
        e = growth_exponent([r["n_events"] for r in ran], [r["wall_s"] for r in ran]) if ran else float("nan")
        for r in group:
            r["exponent"] = None if math.isnan(e) else round(e, 2)


# --- the stages -----------------------------------------------------------------------------------
def twin_config(n_events: int, scale: float = 1.0) -> Any:
    """A twin fleet of about ``n_events`` events: ``ceil(n / 223)`` drivers, the default trips' counts
    scaled (by ``scale`` too: ``--quick`` uses few events per trip); the fleet mode of
    ``experiment=fleet``: Parquet logs of the channels the build reads only, no truth state."""
    from copacc.data.build import BuildConfig, build_channels
    from copacc.data.twin.config import LoggerConfig, TripConfig, TwinConfig
    base = TwinConfig().trips
    drivers = max(1, math.ceil(n_events / max(1, round(EVENTS_PER_DRIVER * scale))))
    f = n_events / (EVENTS_PER_DRIVER * drivers)          # the default trips' counts times f: ~n_events
    trips = {k: TripConfig(type=t.type, n_events=max(1, round(t.n_events * f))) for k, t in base.items()}
    logger = LoggerConfig(formats=["parquet"], write_truth_state=False, channels=sorted(build_channels(BuildConfig())))
    return TwinConfig(n_drivers=drivers, trips=trips, logger=logger)


def engine_for(backend: str, workers: int) -> Any:
    from copacc.engine.engine import Engine
    return Engine(backend=backend, n_workers=workers, threads_per_worker=1, progress=True)


def simulate_and_build(n_target: int, backends: list[str], workers: int, seed: int, workdir: Path,
                       rows: list[dict[str, Any]], scale: float = 1.0) -> Any:
    """Simulate and build a fleet of about ``n_target`` events with each backend; the EventSet (the
    same for every backend: the twin is seeded per driver and the build per trip)."""
    from copacc.data.build import build_eventset
    from copacc.data.twin.dataset import simulate_dataset
    cfg = twin_config(n_target, scale)
    es_out = None
    for backend in backends:
        out = workdir / f"twin-{n_target}-{backend}"
        t = time.perf_counter()
        with engine_for(backend, workers) as eng:
            _log.info("engine %s started in %.1f s", backend, time.perf_counter() - t)
            engine = None if backend == "serial" else eng
            n_sim = sum(trip.n_events for trip in cfg.trips.values()) * cfg.n_drivers
            with measured(rows, "simulate", backend, "simulated", n_sim, fleet=n_target,
                          note=f"drivers: {cfg.n_drivers}") as row:
                ds = simulate_dataset(cfg, seed, out, n_jobs=1, progress=True, engine=engine)
                row["n_events"] = len(ds.events)
            with measured(rows, "build", backend, "simulated", len(ds.events), fleet=n_target) as row:
                es, rep = build_eventset(out / "logs", out / "annotations.csv", trips=out / "trips.csv",
                                         progress=True, engine=engine)
                row["note"] = f"{es.n} kept, {len(rep.skipped)} skipped"
        if es_out is None:
            es_out = es
        elif es.fingerprint != es_out.fingerprint:
            raise RuntimeError(f"the {backend} EventSet differs from the {backends[0]} one at N = {n_target}")
        shutil.rmtree(out, ignore_errors=True)
    return es_out


def resample(X: np.ndarray, A: np.ndarray, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n`` events drawn with replacement from (X, A), jittered (see module docstring)."""
    rng = np.random.default_rng([seed, n])
    idx = rng.integers(0, len(A), n)
    Ar = A[idx]
    Ar += 0.02 * rng.standard_normal(Ar.shape)
    Xr = X[idx]
    Xr += 0.02 * X.std(axis=0) * rng.standard_normal(Xr.shape)
    return Xr, Ar


def component(slot: str, name: str, seed: int, **overrides: Any) -> Any:
    """The zoo component of ``conf/model/<slot>/<name>.yaml`` (``${seed}`` = ``seed``), with overrides."""
    import yaml
    from hydra.utils import instantiate
    cfg = yaml.safe_load((CONF / slot / f"{name}.yaml").read_text())
    cfg = {k: (seed if v == "${seed}" else v) for k, v in cfg.items()}
    return instantiate({**cfg, **overrides})


def fit_stages(X: np.ndarray, A: np.ndarray, data: str, args: argparse.Namespace, rows: list[dict[str, Any]],
               **extra: Any) -> None:
    """The clustering (Ward, minibatch_ward), K selection and pooled hybrid fit on (X, A), with BLAS and
    OpenMP limited to ``args.threads`` threads; ``extra`` goes into every row (the fleet's id)."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=args.threads):
        _fit_stages(X, A, data, args, rows, **extra)


def _fit_stages(X: np.ndarray, A: np.ndarray, data: str, args: argparse.Namespace, rows: list[dict[str, Any]],
                **extra: Any) -> None:
    from sklearn.metrics import adjusted_rand_score

    from copacc.zoo.k_selection import FixedK
    from copacc.zoo.pipeline import HybridProfilePredictor
    n = len(A)
    # every estimator is built (configs read, modules imported) before its stage's clock starts
    ward = component("clusterer", "ward", args.seed, n_clusters=args.k)
    mbw = component("clusterer", "minibatch_ward", args.seed, n_clusters=args.k, **_leaves(args))
    kselect = component("k_selection", "silhouette_stability", args.seed, clusterer=mbw)
    model = HybridProfilePredictor(mbw, FixedK(args.k), component("classifier", "hist_gradient_boosting", args.seed),
                                   component("decoder", "ridge", args.seed))
    fitted: dict[str, np.ndarray] = {}
    ward_gb = 8 * n * (n - 1) / 2 / 1e9
    if ward_gb <= args.ward_max_gb:
        with measured(rows, "cluster ward", "serial", data, n, **extra):
            fitted["ward"] = ward.fit(A).labels_
    else:
        skipped(rows, "cluster ward", "serial", data, n,
                f"condensed distance matrix {ward_gb:.3g} GB > --ward-max-gb {args.ward_max_gb:g}", **extra)
    with measured(rows, "cluster minibatch_ward", "serial", data, n, **extra) as row:
        c = mbw.fit(A)
        fitted["minibatch_ward"] = c.labels_
        row["note"] = f"{c.n_leaves_} leaves" + (" (N <= n_leaves: plain Ward)" if c.exact_ else "")
    if len(fitted) == 2:
        row["ari_vs_ward"] = round(float(adjusted_rand_score(fitted["ward"], fitted["minibatch_ward"])), 4)
        row["ess_vs_ward"] = round(within_ss(A, fitted["minibatch_ward"]) / within_ss(A, fitted["ward"]), 4)
    k_selection_stages(A, data, args, rows, kselect, **extra)
    with measured(rows, "hybrid fit", "serial", data, n, **extra) as row:
        model.fit(X, A)
        row["note"] = ", ".join(f"{k.removesuffix('_s')} {v:.1f} s" for k, v in model.timings_.items())


def k_selection_stages(A: np.ndarray, data: str, args: argparse.Namespace, rows: list[dict[str, Any]],
                       kselect: Any, **extra: Any) -> None:
    """The silhouette-stability K selection on ``A`` (N, L): exact (O(N²)) up to ``--kselect-max``
    events, and sampled (every K clustered on all N, scored on ``--kselect-sample`` of them) at every
    size; where both ran, the sampled row's note gives the exact K and the largest score difference."""
    from sklearn.base import clone
    n = len(A)
    exact = None
    if n <= args.kselect_max:
        with measured(rows, "k_selection exact", "serial", data, n, **extra) as row:
            exact = clone(kselect).fit(A)
            row["note"] = f"silhouette_stability K = {exact.k_}"
    else:
        skipped(rows, "k_selection exact", "serial", data, n,
                f"silhouette is O(N²) time; N > --kselect-max {args.kselect_max:g}", **extra)
    sampled = clone(kselect).set_params(sample_size=int(args.kselect_sample))
    with measured(rows, "k_selection", "serial", data, n, **extra) as row:
        sampled.fit(A)
        row["note"] = (f"silhouette_stability K = {sampled.k_}, silhouettes on "
                       + (f"{int(args.kselect_sample):,} sampled events" if n > args.kselect_sample
                          else "all events (N <= --kselect-sample: exact)"))
    if exact is not None and hasattr(sampled, "scores_"):        # both ran
        gap = max(abs(sampled.scores_[k] - exact.scores_[k]) for k in exact.scores_)
        row["note"] += f" (exact K = {exact.k_}, max |Δ silhouette| = {gap:.3f})"


def within_ss(A: np.ndarray, labels: np.ndarray) -> float:
    """Within-cluster sum of squares of ``A`` (N, L) under ``labels`` (Ward's objective), (m/s²)².

    >>> within_ss(np.array([[0.0], [2.0], [5.0]]), np.array([0, 0, 1]))
    2.0
    """
    return float(sum(((A[labels == k] - A[labels == k].mean(axis=0)) ** 2).sum() for k in np.unique(labels)))


def warm_up(args: argparse.Namespace) -> None:
    """Simulate a 3-event twin and run the fit stages once on 90 synthetic events, untimed: imports,
    numba's compile of the twin's kernel (or its load from numba's cache) and first-call set-up (OpenMP
    pools, scipy/sklearn modules) are not charged to the smallest size."""
    from copacc.data.twin.dataset import simulate_dataset
    with tempfile.TemporaryDirectory(prefix="copacc-bench-fleet-warm-") as tmp:
        simulate_dataset(twin_config(3), args.seed, Path(tmp), n_jobs=1, progress=False)
    rng = np.random.default_rng(0)
    A = np.repeat(np.eye(3, 100) * 2.0, 30, axis=0) + 0.1 * rng.standard_normal((90, 100))
    X = np.repeat(np.eye(3, 11), 30, axis=0) + 0.1 * rng.standard_normal((90, 11))
    fit_stages(X, A, "resampled", argparse.Namespace(**{**vars(args), "n_leaves": 30}), [])


def _leaves(args: argparse.Namespace) -> dict[str, int]:
    return {} if args.n_leaves is None else {"n_leaves": args.n_leaves}


# --- driver ---------------------------------------------------------------------------------------
def run(args: argparse.Namespace) -> list[dict[str, Any]]:
    """All stages at all sizes; the rows (with exponents)."""
    sizes = sorted({int(float(s)) for s in args.sizes})
    sim_sizes = [n for n in sizes if n <= args.simulate_max]
    if not sim_sizes:
        raise SystemExit(f"--sizes {args.sizes}: at least one size <= --simulate-max {args.simulate_max:g} is needed "
                         f"(the larger ones are resampled from a simulated fleet)")
    rows: list[dict[str, Any]] = []
    warm_up(args)
    workdir = Path(tempfile.mkdtemp(prefix="copacc-bench-fleet-"))
    pool = None
    try:
        for n in sim_sizes:
            backends = [b for b in args.backends if b != "serial" or n <= args.serial_max] or args.backends[:1]
            es = simulate_and_build(n, backends, args.workers, args.seed, workdir, rows, args.scale)
            fit_stages(es.contexts, es.profiles, "simulated", args, rows, fleet=n)
            pool = es
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    for n in sizes:
        if n > args.simulate_max:
            X, A = resample(pool.contexts, pool.profiles, n, args.seed)
            fit_stages(X, A, "resampled", args, rows)
            del X, A
    add_exponents(rows, args.exponent_min)
    return rows


def end_to_end(rows: list[dict[str, Any]]) -> tuple[int, float, str] | None:
    """The largest simulated fleet whose simulation, build and pooled hybrid fit all ran: (events
    simulated, seconds, the sum spelt out) — the faster backend of the simulation and of the build,
    plus the K selection (if it ran) and the hybrid fit. None if no fleet got that far."""
    for fleet in sorted({r["fleet"] for r in rows if r.get("fleet") is not None}, reverse=True):
        mine = [r for r in rows if r.get("fleet") == fleet and r.get("wall_s")]
        stages = {r["stage"] for r in mine}
        if not {"simulate", "build", "hybrid fit"} <= stages:
            continue
        parts = [min((r for r in mine if r["stage"] == st), key=lambda r: r["wall_s"]) for st in ("simulate", "build")]
        parts += [r for r in mine if r["stage"] in ("k_selection", "hybrid fit")]
        how = " + ".join(f"{r['stage']} ({r['backend']}) {r['wall_s']:.0f} s" for r in parts)
        return parts[0]["n_events"], sum(r["wall_s"] for r in parts), how
    return None


def fmt(rows: list[dict[str, Any]]) -> list[dict[str, str]]:
    """Rows for the printed / README table (empty cells for missing values)."""
    def cell(k: str, v: Any) -> str:
        if v is None or (isinstance(v, float) and math.isnan(v)):
            return ""
        if k == "wall_s":
            return f"{v:.3g}" if v < 100 else f"{v:.0f}"
        if k == "n_events":
            return f"{v:,}"
        return str(v)
    return [{k: cell(k, r.get(k)) for k in COLUMNS} for r in rows]


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", nargs="+", default=["1e3", "1e4", "1e5", "1e6"], help="fleet sizes in events")
    ap.add_argument("--simulate-max", type=float, default=1e4, help="largest size simulated; larger ones are resampled")
    ap.add_argument("--backends", nargs="+", default=["serial", "dask"], choices=["serial", "dask"],
                    help="backends of the parallel stages (simulation, build)")
    ap.add_argument("--serial-max", type=float, default=math.inf,
                    help="largest size simulated and built serially too (the slow reference); above it, the engine only")
    ap.add_argument("--workers", type=int, default=2, help="worker processes of the local Dask cluster")
    ap.add_argument("--k", type=int, default=3, help="K of the clusterings and the hybrid fit")
    ap.add_argument("--n-leaves", type=int, default=None, help="minibatch_ward leaves (default: its config's)")
    ap.add_argument("--ward-max-gb", type=float, default=2.0, help="largest condensed matrix Ward may build")
    ap.add_argument("--kselect-max", type=float, default=1e4, help="largest N of the exact (O(N²)) silhouette K selection")
    ap.add_argument("--kselect-sample", type=float, default=2000,
                    help="events the sampled silhouette K selection scores (at every size)")
    ap.add_argument("--threads", type=int, default=1, help="BLAS / OpenMP threads of the fit stages")
    ap.add_argument("--exponent-min", type=float, default=0.0,
                    help="fit the growth exponents over the sizes with at least this many events")
    ap.add_argument("--scale", type=float, default=1.0, help=argparse.SUPPRESS)   # events per driver, x223
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true",
                    help="a smoke run: 40 simulated events (one driver), 300 and 2000 resampled, serial only")
    ap.add_argument("--readme", action="store_true", help="rewrite docs/scale.md's gen:bench-fleet block")
    ap.add_argument("--no-csv", action="store_true", help="do not append to benchmarks/results/")
    args = ap.parse_args(argv)
    if args.quick:
        args.sizes, args.simulate_max, args.scale, args.kselect_max = ["40", "300", "2e3"], 40, 0.2, 300
        args.kselect_sample = 200
        if "--backends" not in (sys.argv[1:] if argv is None else argv):
            args.backends = ["serial"]
        if args.n_leaves is None:
            args.n_leaves = 100
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    for name in ("copacc", "distributed", "copacc.data"):
        logging.getLogger(name).setLevel(logging.ERROR)      # skip lists are summarised in the build row
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    rows = run(args)
    wall = time.perf_counter() - t0
    stamp = time.strftime("%Y-%m-%d")
    if not args.no_csv:
        append_rows("fleet_quick" if args.quick else "fleet", [{"date": stamp, **{k: r.get(k) for k in COLUMNS}}
                                                               for r in rows])
    table = markdown(fmt(rows))
    print(table)
    e2e = end_to_end(rows)
    verdict = "" if e2e is None else (f"Largest fleet done end to end (simulate, build, K selection, pooled hybrid fit) "
                                      f"on this machine: {e2e[0]:,} events in {e2e[1]:.0f} s ({e2e[2]}).")
    print(verdict)
    print(f"benchmark wall time {wall:.0f} s (1-minute load average at the start {load:.1f} on {os.cpu_count()} cores)")
    if args.readme:
        cmd = " ".join(["python benchmarks/bench_fleet.py", *(sys.argv[1:] if argv is None else argv)])
        body = (f"Measured by `{cmd}` ({stamp}, this {os.cpu_count()}-core machine, shared: load average "
                f"{load:.1f} at the start; whole run {wall / 60:.0f} min). "
                f"Sizes up to {args.simulate_max:,.0f} events are simulated twins (simulate and build in this "
                f"process and on a local Dask cluster of {args.workers} workers); larger ones are resampled "
                f"from the largest simulated fleet with jitter. `exponent`: slope of log time against log N "
                f"per stage{f' over the sizes of at least {args.exponent_min:,.0f} events' if args.exponent_min else ''}; memory: peak RSS of the process and its workers during the stage. "
                f"Hybrid fit: minibatch_ward, K = {args.k}, hist gradient boosting, ridge decoder.\n\n"
                + table + ("\n\n" + verdict if verdict else ""))
        from copacc.report.blocks import write_block
        try:
            write_block(ROOT / "docs" / "scale.md", "bench-fleet", body)
        except ValueError as err:
            _log.error("%s; the block to add:\n<!-- gen:bench-fleet -->\n%s\n<!-- /gen:bench-fleet -->", err, body)
    return [{k: r.get(k) for k in COLUMNS} for r in rows]


if __name__ == "__main__":
    main()
