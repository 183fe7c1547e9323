"""Simulating a whole twin data set: drivers x trips, written as a car's logger would, plus truth.

Output folder layout::

    manifest.json            config, seed, counts, file hashes and the data set fingerprint
    trips.csv                trip, driver, trip_type, duration_s, n_events (experiment metadata)
    annotations.csv          trip, event, t0, t_end  (as a human annotator makes them: jittered)
    logs/<trip>.parquet      multi-rate logged channels, grouped layout (see copacc.data.twin.logger)
    logs/<trip>.mf4          the same as MDF4 (when "mdf4" is in logger.formats)
    truth/events.parquet     per-event ground truth: true t0/t_end, intent, desired profile, override,
                             the encounter it came from (``episode``, see :func:`trip_encounters`)
    truth/manoeuvres.parquet the lateral manoeuvres that are not overtakes (courtesy lane changes, drifts)
    truth/drivers.json       each driver's personal parameters
    truth/<trip>_state.parquet  noise-free 100 Hz state (when logger.write_truth_state)

Trip ids are ``<driver>_<trip name>``, e.g. ``d000_trip1``. Every random draw comes from a stream
keyed by (seed, driver, trip, episode), so the result does not depend on ``n_jobs`` or the batch size.

Examples
--------
>>> import tempfile, pathlib
>>> from copacc.data.twin.config import TwinConfig, TripConfig, LoggerConfig
>>> cfg = TwinConfig(trips={"t": TripConfig(type="manual", n_events=2)}, logger=LoggerConfig(formats=["parquet"]))
>>> info = simulate_dataset(cfg, seed=0, out_dir=pathlib.Path(tempfile.mkdtemp()), progress=False)
>>> int(info.events["event"].count())
2
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from copacc import __version__
from copacc.data.provenance import TWIN_SOURCES, source_digest
from copacc.data.twin.acc import AccReferencePolicy
from copacc.data.twin.config import DriverConfig, TripConfig, TwinConfig
from copacc.data.twin.driver import DriverParams, sample_fleet
from copacc.data.twin.logger import log_trip, write_mdf4, write_parquet
from copacc.data.twin.scenario import TRIP_CODES, concat_encounters, sample_encounters
from copacc.data.twin.simulate import simulate_batch
from copacc.data.twin.trip import TRIP_STATE_CHANNELS, assemble_trip
from copacc.locks import file_lock

__all__ = ["TwinDataset", "TwinSimulationError", "simulate_dataset", "cached_dataset", "config_key",
           "load_dataset", "trip_encounters", "chosen_episodes"]

_log = logging.getLogger(__name__)
FORMAT_VERSION = 2    # 2: the grouped Parquet logs store integer counts (copacc.data.twin.logger)


class TwinSimulationError(RuntimeError):
    """The simulation could not produce what the config asks for (names the trip and the remedy)."""


@dataclass
class TwinDataset:
    """A simulated data set on disk and its tables."""

    root: Path
    manifest: dict[str, Any]
    trips: pd.DataFrame
    annotations: pd.DataFrame
    events: pd.DataFrame

    @property
    def fingerprint(self) -> str:
        return str(self.manifest["fingerprint"])


def config_key(cfg: TwinConfig, seed: int) -> str:
    """Short hash of everything that determines the data set: config, seed, format, version and the
    simulator's source code (:mod:`copacc.data.provenance`), so a code change never reuses old data."""
    blob = json.dumps({"cfg": cfg.to_dict(), "seed": seed, "format": FORMAT_VERSION, "version": __version__,
                       "code": source_digest(TWIN_SOURCES)}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _episode_seeds(seed: int, d: int, ti: int, n: int) -> np.ndarray:
    return np.array([np.random.SeedSequence([seed, d, ti, 1, e]).generate_state(1)[0] for e in range(n)],
                    dtype=np.uint64)


def _simulate_unit(cfg: TwinConfig, seed: int, drivers: list[tuple[int, DriverConfig]], out_dir: Path,
                   policy: AccReferencePolicy | None) -> list[dict[str, Any]]:
    """Simulate all trips of a group of drivers in shared batches, then assemble, log and write each trip."""
    parts, owners, index = [], [], []
    for j, (d_idx, drv) in enumerate(drivers):
        for t_idx, (name, trip) in enumerate(cfg.trips.items()):
            n_sim = int(math.ceil(trip.n_events * (1 + cfg.sim.oversample))) + 2
            codes = np.full(n_sim, TRIP_CODES[trip.type])
            parts.append(sample_encounters(codes, cfg, drv, np.random.default_rng([seed, d_idx, t_idx, 0])))
            owners.append((j, d_idx, t_idx, name, trip, n_sim, _episode_seeds(seed, d_idx, t_idx, n_sim)))
            index.append(np.full(n_sim, j))
    enc = concat_encounters(parts)
    seeds = np.concatenate([o[-1] for o in owners])
    params = DriverParams.stack([drv for _, drv in drivers], np.concatenate(index))
    B = cfg.sim.batch_episodes
    batches = []
    for lo in range(0, enc.n, B):
        sl = slice(lo, min(enc.n, lo + B))
        sub_params = DriverParams(**{k: _slice_param(v, sl) for k, v in vars(params).items()})
        batches.append((lo, simulate_batch(enc.subset(sl), cfg, sub_params, seeds[sl], policy=policy)))

    def locate(i: int) -> tuple[Any, int]:
        for lo, res in reversed(batches):
            if i >= lo:
                return res, i - lo
        raise IndexError(i)

    jobs = []
    first = 0
    for _j, d_idx, t_idx, name, trip, n_sim, _ in owners:
        chosen, positions = [], []
        discarded = 0
        for i in range(first, first + n_sim):
            if len(chosen) == trip.n_events:
                break
            res, col = locate(i)
            if res.complete[col]:
                chosen.append((res, col))
                positions.append(i - first)
            else:
                discarded += 1
        trip_id = f"d{d_idx:03d}_{name}"
        if len(chosen) < trip.n_events:
            raise TwinSimulationError(
                f"trip {trip_id}: only {len(chosen)} of {trip.n_events} encounters completed an overtake "
                f"within twin.sim.max_episode_s={cfg.sim.max_episode_s}; raise twin.sim.max_episode_s or "
                f"twin.sim.oversample")
        if discarded:
            _log.warning("trip %s: %d encounter(s) did not complete an overtake within %.0f s and were replaced",
                         trip_id, discarded, cfg.sim.max_episode_s)
        jobs.append((cfg, seed, d_idx, t_idx, trip_id, trip, chosen, positions, discarded, out_dir))
        first += n_sim
    # writing is mostly compression in pyarrow/zlib, which releases the GIL: two threads overlap it
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(lambda job: _write_trip(*job), jobs))


def trip_encounters(cfg: TwinConfig, seed: int, trip: str, driver: int = 0) -> tuple[Any, DriverConfig, np.ndarray]:
    """The encounters a data set of (``cfg``, ``seed``) simulated for one trip of one driver, exactly.

    Returns the encounters (``n_sim`` of them: the trip's events plus the oversampled spares, in
    trip order), the driver's parameters and the per-encounter seeds. Simulating them
    with :func:`~copacc.data.twin.simulate.simulate_batch` reproduces the data set's episodes (every
    random draw is keyed by (seed, driver, trip, episode)); :func:`chosen_episodes` says which of them
    are the trip's events (the truth's ``episode`` column: the same positions). The closed loop
    re-runs them with another ACC.
    """
    names = list(cfg.trips)
    if trip not in names:
        raise ValueError(f"trip {trip!r} is not in the twin config (twin.trips has {names})")
    fleet = sample_fleet(cfg, np.random.default_rng([seed, 99991]))
    if not 0 <= driver < len(fleet):
        raise ValueError(f"driver {driver} is not in the fleet of {len(fleet)} driver(s)")
    t_idx, tc = names.index(trip), cfg.trips[trip]
    n_sim = int(math.ceil(tc.n_events * (1 + cfg.sim.oversample))) + 2
    enc = sample_encounters(np.full(n_sim, TRIP_CODES[tc.type]), cfg, fleet[driver],
                            np.random.default_rng([seed, driver, t_idx, 0]))
    return enc, fleet[driver], _episode_seeds(seed, driver, t_idx, n_sim)


def chosen_episodes(complete: np.ndarray, n_events: int) -> np.ndarray:
    """Positions of the encounters that became a trip's events: the first ``n_events`` complete ones."""
    return np.flatnonzero(np.asarray(complete, bool))[:n_events]


def _slice_param(v: Any, sl: slice) -> Any:
    if isinstance(v, dict):
        return {k: a[sl] for k, a in v.items()}
    if isinstance(v, list):
        return [a[sl] for a in v]
    return v[sl]


def _write_trip(cfg: TwinConfig, seed: int, d_idx: int, t_idx: int, trip_id: str, trip: TripConfig,
                chosen: list[tuple[Any, int]], positions: list[int], discarded: int, out_dir: Path) -> dict[str, Any]:
    """Assemble one trip from its encounters, log it and write its files (``positions``: each event's
    encounter among the trip's, the ``episode`` column of the truth)."""
    driver_id = f"d{d_idx:03d}"
    tl = assemble_trip(trip_id, driver_id, trip.type, chosen, cfg, cfg.logger.profile_points, (seed, d_idx, t_idx))
    start = _trip_start(cfg.start_time, d_idx, t_idx)
    groups = log_trip(tl.t_s, tl.state, cfg.logger, np.random.default_rng([seed, d_idx, t_idx, 2]))
    files = []
    if "parquet" in cfg.logger.formats:
        write_parquet(out_dir / "logs" / f"{trip_id}.parquet", trip_id, groups, cfg.logger, start)
        files.append(f"logs/{trip_id}.parquet")
    if "mdf4" in cfg.logger.formats:
        write_mdf4(out_dir / "logs" / f"{trip_id}.mf4", groups, start)
        files.append(f"logs/{trip_id}.mf4")
    if cfg.logger.write_truth_state:
        write_state(out_dir / "truth" / f"{trip_id}_state.parquet", tl.t_s, tl.state)
        files.append(f"truth/{trip_id}_state.parquet")
    ev = tl.events
    rng_ann = np.random.default_rng([seed, d_idx, t_idx, 3])
    jit = cfg.logger.annotation_jitter_s
    t0a = np.round(ev["t0_s"].to_numpy() + rng_ann.normal(0, jit, len(ev)), 2)
    tea = np.round(ev["t_end_s"].to_numpy() + rng_ann.normal(0, jit, len(ev)), 2)
    tea = np.maximum(tea, t0a + 1.0)
    ev = ev.assign(t0_annotated_s=t0a, t_end_annotated_s=tea, episode=np.asarray(positions, np.int64))
    return {"events": ev, "files": files, "manoeuvres": tl.manoeuvres,
            "trip": {"trip": trip_id, "driver": driver_id, "trip_type": trip.type, "start_time": start,
                     "duration_s": round(float(tl.t_s[-1]), 3), "n_events": len(ev),
                     "discarded_encounters": discarded}}


def write_state(path: Path, t_s: np.ndarray, state: dict[str, np.ndarray]) -> None:
    """Write a trip's noise-free 100 Hz state (column ``t`` plus one float32 column per channel)."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    table = pa.table({"t": t_s, **{ch: state[ch] for ch in TRIP_STATE_CHANNELS}})
    # floats of smooth signals: byte-stream split + zstd, no dictionary (half the size, a third of the time)
    pq.write_table(table, path, compression="zstd", compression_level=1, use_dictionary=False,
                   use_byte_stream_split=True)


def _trip_start(start_time: str, d_idx: int, t_idx: int) -> str:
    import datetime as _dt
    t = _dt.datetime.fromisoformat(start_time) + _dt.timedelta(days=d_idx, hours=3 * t_idx)
    return t.isoformat()


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _unit_task(args: tuple[Any, ...]) -> list[dict[str, Any]]:
    """:func:`_simulate_unit` of one argument tuple (an engine task)."""
    return _simulate_unit(*args)


def drivers_per_task(cfg: TwinConfig, policy: AccReferencePolicy | None = None) -> int:
    """How many drivers one simulation task (a process, a Dask task) takes.

    The NumPy loop (an ACC reference ``policy``, or the kernel switched off) steps its episodes
    together, so drivers are grouped up to ``twin.sim.batch_episodes`` episodes. The compiled loop
    steps one episode at a time: a group buys it nothing and costs memory (every episode's 100 Hz
    state is kept until its trip is written), so each driver is its own task. The files do not depend on the grouping (``tests/data/twin/test_reproducibility.py``).

    Examples
    --------
    >>> drivers_per_task(TwinConfig())          # the compiled loop
    1
    """
    from copacc.data.twin import simulate
    if policy is None and simulate.USE_KERNEL:
        return 1
    per_driver = sum(int(math.ceil(t.n_events * (1 + cfg.sim.oversample))) + 2 for t in cfg.trips.values())
    return max(1, cfg.sim.batch_episodes // per_driver)


def simulate_dataset(cfg: TwinConfig, seed: int, out_dir: Path, n_jobs: int = 1, progress: bool = True,
                     policy: AccReferencePolicy | None = None, engine: Any = None) -> TwinDataset:
    """Simulate every driver's trips and write the data set to ``out_dir``.

    Parameters
    ----------
    cfg : TwinConfig
        Validated twin configuration.
    seed : int
        Root seed; same config and seed give byte-identical files.
    out_dir : Path
        Output folder (created; existing files of the same names are overwritten).
    n_jobs : int
        Worker processes (joblib); results do not depend on it.
    progress : bool
        Show a progress bar over trips.
    policy : AccReferencePolicy, optional
        Acceleration-reference hook for the ACC (closed-loop evaluation); off by default.
    engine : copacc.engine.Engine, optional
        An entered engine: each group of drivers is one task on its cluster (instead of ``n_jobs``
        local processes). The workers write into ``out_dir``, so it must be a folder they all see.
        Same files either way.
    """
    out_dir = Path(out_dir)
    for sub in ("logs", "truth"):
        (out_dir / sub).mkdir(parents=True, exist_ok=True)
    fleet = sample_fleet(cfg, np.random.default_rng([seed, 99991]))
    chunk = drivers_per_task(cfg, policy)
    units = [list(enumerate(fleet))[i:i + chunk] for i in range(0, len(fleet), chunk)]
    if engine is not None:
        outs = engine.map(_unit_task, [(cfg, seed, u, out_dir, policy) for u in units],
                          keys=[f"drivers-{u[0][0]:05d}" for u in units], desc="twin: driver groups")
        bad = [o for o in outs if not o.ok]
        if bad:
            raise TwinSimulationError(f"{len(bad)} driver group(s) failed, the first ({bad[0].key}): {bad[0].error}")
        it = (o.value for o in outs)
    elif n_jobs == 1:
        it = (_simulate_unit(cfg, seed, u, out_dir, policy) for u in units)
    else:
        from joblib import Parallel, delayed
        it = Parallel(n_jobs=n_jobs, return_as="generator")(
            delayed(_simulate_unit)(cfg, seed, u, out_dir, policy) for u in units)
    results = []
    from tqdm.auto import tqdm
    with tqdm(total=len(fleet) * len(cfg.trips), desc="twin: simulating trips", unit="trip",
              disable=not progress) as bar:
        for rs in it:
            results.extend(rs)
            bar.update(len(rs))
    events = pd.concat([r["events"] for r in results], ignore_index=True)
    trips = pd.DataFrame([r["trip"] for r in results])
    files = [f for r in results for f in r["files"]]
    ann = events[["trip", "event", "t0_annotated_s", "t_end_annotated_s"]].rename(
        columns={"t0_annotated_s": "t0", "t_end_annotated_s": "t_end"})
    ann.to_csv(out_dir / "annotations.csv", index=False)
    trips.to_csv(out_dir / "trips.csv", index=False)
    events.to_parquet(out_dir / "truth" / "events.parquet", compression="zstd", index=False)
    mans = [r["manoeuvres"] for r in results if len(r["manoeuvres"])]
    man_df = pd.concat(mans, ignore_index=True) if mans else results[0]["manoeuvres"].iloc[:0]
    man_df.to_parquet(out_dir / "truth" / "manoeuvres.parquet", compression="zstd", index=False)
    with open(out_dir / "truth" / "drivers.json", "w") as f:
        json.dump({f"d{i:03d}": vars(d) for i, d in enumerate(fleet)}, f, indent=1, sort_keys=True)
    files += ["annotations.csv", "trips.csv", "truth/events.parquet", "truth/manoeuvres.parquet", "truth/drivers.json"]
    hashes = {f: _sha256(out_dir / f) for f in sorted(files)}
    fp = hashlib.sha256(json.dumps(hashes, sort_keys=True).encode()).hexdigest()
    manifest = {
        "copacc_version": __version__, "format_version": FORMAT_VERSION, "seed": seed,
        "config_key": config_key(cfg, seed), "code_digest": source_digest(TWIN_SOURCES), "config": cfg.to_dict(),
        "counts": {"drivers": len(fleet), "trips": len(trips), "events": len(events),
                   "by_mode": {k: int(v) for k, v in events["mode"].value_counts().sort_index().items()}},
        "files": hashes, "fingerprint": fp,
    }
    with open(out_dir / "manifest.json", "w") as f:
        json.dump(manifest, f, indent=1, sort_keys=True, default=str)
    return TwinDataset(out_dir, manifest, trips, ann, events)


def load_dataset(root: Path) -> TwinDataset:
    """Open a data set written by :func:`simulate_dataset`."""
    root = Path(root)
    mpath = root / "manifest.json"
    if not mpath.is_file():
        raise FileNotFoundError(f"{mpath}: no twin manifest (is {root} a twin data set folder?)")
    manifest = json.loads(mpath.read_text())
    return TwinDataset(root, manifest, pd.read_csv(root / "trips.csv"), pd.read_csv(root / "annotations.csv"),
                       pd.read_parquet(root / "truth" / "events.parquet"))


def cached_dataset(cfg: TwinConfig, seed: int, cache_root: Path, n_jobs: int = 1, progress: bool = True,
                   force: bool = False, engine: Any = None) -> tuple[TwinDataset, bool]:
    """Return the data set for (cfg, seed) from ``cache_root``, simulating it if absent.

    Returns the data set and whether it was reused from the cache. A folder is only reused when its
    manifest is complete (it is written last, after a build into a temporary folder). Safe when
    several processes ask for the same data set at once (one simulates, the others wait).
    """
    cache_root = Path(cache_root)
    key = config_key(cfg, seed)
    target = cache_root / f"twin-{key}"
    if target.is_dir() and (target / "manifest.json").is_file() and not force:
        return load_dataset(target), True
    cache_root.mkdir(parents=True, exist_ok=True)
    # several processes (the workers of a sweep) may ask for the same data set at once: the first
    # simulates it under the lock, into a folder of its own, and publishes it with one rename; the
    # others wait and reuse it. A failed simulation leaves no temporary folder behind.
    with file_lock(cache_root / f".twin-{key}.lock"):
        if target.is_dir() and (target / "manifest.json").is_file() and not force:
            return load_dataset(target), True
        tmp = Path(tempfile.mkdtemp(prefix=f".tmp-twin-{key}-", dir=cache_root))
        _log.info("simulating the twin's data set (seed %d: %d driver(s) x %d events) into %s; later runs reuse it",
                  seed, int(cfg.n_drivers), sum(int(t.n_events) for t in cfg.trips.values()), target)
        try:
            simulate_dataset(cfg, seed, tmp, n_jobs=n_jobs, progress=progress, engine=engine)
            if target.exists():
                shutil.rmtree(target)
            tmp.rename(target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
    return load_dataset(target), False
