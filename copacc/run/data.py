"""Data acquisition for the tasks: the configured EventSet (the twin by default, cached; or your logs).

Three sources, by config key: ``eventset=<folder>`` (a prebuilt EventSet, used as is), ``logs=<folder>``
(your logs, built once into ``<logs>/../eventset-<logs name>-<key>`` and reused while the files, the
annotations, the channel map and the build config stay the same — see :func:`logs_key`), or neither
(the digital twin, cached).

Examples
--------
>>> from omegaconf import OmegaConf
>>> build_key(OmegaConf.create({"a": 1})) == build_key(OmegaConf.create({"a": 1}))
True
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import shutil
from pathlib import Path
from typing import Any

import numpy as np
from hydra.errors import InstantiationException
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from copacc.data.twin.config import TwinConfig, TwinConfigError

__all__ = ["build_twin_config", "build_key", "get_eventset", "logs_key", "load_prebuilt", "truth_intents"]

_log = logging.getLogger("copacc.eventset")


def build_twin_config(cfg: DictConfig) -> TwinConfig:
    """Instantiate and validate ``cfg.twin``; a bad value raises :class:`TwinConfigError` naming the key."""
    try:
        return instantiate(cfg.twin)
    except InstantiationException as err:
        cause = err.__cause__
        while cause is not None and not isinstance(cause, TwinConfigError):
            cause = cause.__cause__
        if isinstance(cause, TwinConfigError):
            raise cause from None
        msg = str(err)
        if "TwinConfigError" in msg or "invalid: expected" in msg:
            raise TwinConfigError(msg.split(":", 1)[-1].strip()) from None
        raise TwinConfigError(f"twin config could not be built: {msg}") from None


def build_key(bcfg: Any) -> str:
    """Hash of the build config and the builder's source code (a code change never reuses an EventSet)."""
    from copacc.data.provenance import BUILD_SOURCES, source_digest
    plain = dataclasses.asdict(bcfg) if dataclasses.is_dataclass(bcfg) else OmegaConf.to_container(bcfg)
    blob = json.dumps({"build": plain, "code": source_digest(BUILD_SOURCES)}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def get_eventset(cfg: DictConfig, quiet: bool = False, engine: Any = None) -> tuple[Any, Any, Path]:
    """The EventSet of the configured data (twin by default; cached), the twin data set (or None) and
    the EventSet folder. With an entered :class:`copacc.engine.Engine`, the twin's simulation and the
    EventSet build run their groups of drivers and their trips on it."""
    from copacc.app_configs import check_config
    from copacc.data.build import build_eventset
    from copacc.data.eventset import EventSet
    from copacc.data.ingest.channel_map import load_channel_map
    from copacc.data.twin.dataset import cached_dataset

    check_config(cfg)
    if cfg.get("eventset"):
        if cfg.logs is not None:
            raise ValueError("config keys 'eventset' and 'logs' both set: give a prebuilt EventSet or logs to build "
                             "one from, not both")
        return load_prebuilt(cfg)
    bcfg = instantiate(cfg.build)
    ds = None
    if cfg.logs is None:
        ds, _ = cached_dataset(build_twin_config(cfg), int(cfg.seed), Path(cfg.cache_dir), n_jobs=int(cfg.n_jobs),
                               progress=bool(cfg.progress) and not quiet, engine=engine)
        logs, ann, trips, cmap = ds.root / "logs", ds.root / "annotations.csv", ds.root / "trips.csv", None
        out = Path(cfg.eventset_out) if cfg.eventset_out else ds.root / f"eventset-{build_key(bcfg)}"
        if (out / "eventset.json").is_file() and not cfg.force:
            _log.info("reused cached EventSet %s", out)
            return EventSet.load(out), ds, out
        from copacc.locks import file_lock
        with file_lock(out.parent / f".{out.name}.lock"):      # sweep workers: one builds, the others reuse
            if (out / "eventset.json").is_file() and not cfg.force:
                return EventSet.load(out), ds, out
            parts = out.parent / f".{out.name}.trips"       # per-trip results: an interrupted build resumes
            es, _ = build_eventset(logs, ann, channel_map=None, trips=trips, cfg=bcfg,
                                   progress=bool(cfg.progress) and not quiet, engine=engine, task_dir=parts)
            es.save(out)
            shutil.rmtree(parts, ignore_errors=True)
            return es, ds, out
    logs = Path(cfg.logs)
    ann = Path(cfg.annotations) if cfg.annotations else logs.parent / "annotations.csv"
    trips = Path(cfg.trips) if cfg.trips else None
    cmap = load_channel_map(cfg.channels) if cfg.channels else None
    key = logs_key(cfg, bcfg, cmap)
    out = Path(cfg.eventset_out) if cfg.eventset_out else logs.parent / f"eventset-{logs.name}-{key}"
    from copacc.locks import file_lock
    out.parent.mkdir(parents=True, exist_ok=True)
    with file_lock(out.parent / f".{out.name}.lock"):          # sweep workers: one builds, the others reuse
        if (out / "eventset.json").is_file() and not cfg.force:
            old = EventSet.load(out)
            if old.meta.get("inputs_key") == key:
                _log.info("reused the EventSet of these logs %s (same files, annotations, map and build config)", out)
                return old, None, out
            _log.info("%s holds an EventSet of other inputs: rebuilding it", out)
        parts = out.parent / f".{out.name}.trips"           # per-trip results: an interrupted build resumes
        es, _ = build_eventset(logs, ann, channel_map=cmap, trips=trips, cfg=bcfg,
                               progress=bool(cfg.progress) and not quiet, engine=engine, task_dir=parts)
        es.meta["inputs_key"] = key
        es.save(out)
        shutil.rmtree(parts, ignore_errors=True)
    return es, None, out


def logs_key(cfg: DictConfig, bcfg: Any, cmap: Any = None) -> str:
    """Digest of what an EventSet of your logs depends on: every log file (name, size, modification
    time), the annotations, trips and channel-map files (content), the build config and the builder's code.

    Two folders of logs, or the same folder after a log changed, never share an EventSet folder.
    ``cmap`` is the channel map already loaded from ``cfg.channels`` (None without one).
    """
    logs = Path(cfg.logs)
    files = sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in logs.iterdir() if p.is_file())

    def content(p: Any) -> str | None:
        if not p:
            return None
        q = Path(p)
        return hashlib.sha256(q.read_bytes()).hexdigest() if q.is_file() else str(p)
    blob = json.dumps({"logs": str(logs.resolve()), "files": files,
                       "annotations": content(cfg.annotations or logs.parent / "annotations.csv"),
                       "trips": content(cfg.trips), "channels": None if cmap is None else repr(sorted(cmap.channels.items())),
                       "time_unit": None if cmap is None else cmap.time_unit, "build": build_key(bcfg)},
                      sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:12]


def load_prebuilt(cfg: DictConfig) -> tuple[Any, None, Path]:
    """The EventSet folder given as ``eventset=<folder>`` (checked against its recorded fingerprint)."""
    from copacc.data.eventset import EventSet
    folder = Path(cfg.eventset)
    if not (folder / "eventset.json").is_file():
        raise FileNotFoundError(f"config key 'eventset': {folder} is not an EventSet folder (expected "
                                f"eventset.json and eventset.parquet, as written by copacc.cli.eventset)")
    _log.info("using the prebuilt EventSet %s", folder)
    return EventSet.load(folder), None, folder


def truth_intents(ds: Any, es: Any) -> np.ndarray | None:
    """The twin's true intent of every event of ``es`` (None without a twin data set)."""
    if ds is None:
        return None
    import pandas as pd
    ev = ds.events.set_index(["trip", "event"])
    return ev.loc[pd.MultiIndex.from_arrays([es.trip, es.event]), "intent"].to_numpy()
