"""Idempotent tasks: results kept under a key of (unit, data fingerprint, config hash).

A fleet job fits one model per driver; if the job (or the machine) dies half-way, the rerun must
redo only the drivers that are missing. :class:`TaskStore` keeps each finished task's result in its
own file, written atomically (temporary file, then one rename) the moment the task completes, under
:func:`task_key` of

* the **unit** (a driver id, a group of trips, a sweep job),
* the **data fingerprint** (:attr:`copacc.data.eventset.EventSet.fingerprint`: other data, other key),
* the **config hash** (:func:`config_hash` of everything the result depends on: model, protocol, seed).

:func:`run_keyed` submits only the units whose key has no result yet; a unit that fails is recorded
with its error (``<key>.error.txt``, its traceback) and is tried again on the next run. A result
file that cannot be read (a torn write by a dying disk) is reported and recomputed, never used.

Examples
--------
>>> import tempfile
>>> from copacc.engine.engine import Engine
>>> store = TaskStore(tempfile.mkdtemp())
>>> with Engine(backend="serial", progress=False) as eng:
...     r = run_keyed(eng, store, len, {"d000": "abc", "d001": "de"}, fingerprint="f0", config={"k": 1})
>>> r.values, r.computed
({'d000': 3, 'd001': 2}, ['d000', 'd001'])
>>> with Engine(backend="serial", progress=False) as eng:
...     r = run_keyed(eng, store, len, {"d000": "abc", "d001": "de"}, fingerprint="f0", config={"k": 1})
>>> r.computed, r.reused
([], ['d000', 'd001'])
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import pickle
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from copacc.engine.engine import Engine, Outcome

__all__ = ["TaskStore", "KeyedRun", "task_key", "config_hash", "run_keyed"]

_log = logging.getLogger("copacc.engine")


def config_hash(config: Any) -> str:
    """SHA-256 (16 hex digits) of a JSON-able config: sorted keys, so equal configs hash equal.

    Examples
    --------
    >>> config_hash({"b": 1, "a": [1, 2]}) == config_hash({"a": [1, 2], "b": 1})
    True
    """
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]


def task_key(unit: str, fingerprint: str, cfg_hash: str) -> str:
    """The key of one task: readable unit, then a digest of (unit, fingerprint, config hash).

    Examples
    --------
    >>> task_key("d007", "fp", "c1").startswith("d007-")
    True
    >>> task_key("d007", "fp", "c1") != task_key("d007", "fp", "c2")
    True
    """
    digest = hashlib.sha256(f"{unit}\x00{fingerprint}\x00{cfg_hash}".encode()).hexdigest()[:20]
    safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in str(unit))[:60]
    return f"{safe}-{digest}"


class TaskStore:
    """A folder of task results, one pickle per key (see module docstring).

    Parameters
    ----------
    root : path
        The folder (created on first write).
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def _path(self, key: str, suffix: str) -> Path:
        return self.root / f"{key}{suffix}"

    def has(self, key: str) -> bool:
        return self._path(key, ".pkl").is_file()

    def get(self, key: str) -> Any:
        """The stored result of ``key``; ``KeyError`` if missing or unreadable (then it is recomputed)."""
        p = self._path(key, ".pkl")
        try:
            with open(p, "rb") as f:
                return pickle.load(f)
        except FileNotFoundError:
            raise KeyError(key) from None
        except (pickle.UnpicklingError, EOFError, AttributeError, ImportError) as err:
            _log.warning("task store %s: result of %s unreadable (%s): recomputing it", self.root, key, err)
            raise KeyError(key) from None

    def _write(self, path: Path, data: bytes) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=self.root)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def put(self, key: str, value: Any, meta: Mapping[str, Any] | None = None) -> None:
        """Store ``value`` under ``key`` (atomically) and clear an earlier error of that key."""
        self._write(self._path(key, ".pkl"), pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL))
        self._write(self._path(key, ".json"), json.dumps({"key": key, "saved": time.time(), **(meta or {})},
                                                         sort_keys=True, default=str).encode())
        self._path(key, ".error.txt").unlink(missing_ok=True)

    def put_error(self, key: str, error: str) -> None:
        """Record that the task ``key`` failed (its traceback); it is tried again next time."""
        self._write(self._path(key, ".error.txt"), error.encode())

    def error(self, key: str) -> str | None:
        p = self._path(key, ".error.txt")
        return p.read_text() if p.is_file() else None

    def keys(self) -> list[str]:
        """Keys with a stored result."""
        return sorted(p.stem for p in self.root.glob("*.pkl")) if self.root.is_dir() else []


@dataclass
class KeyedRun:
    """What :func:`run_keyed` did: results and errors per unit, and which units ran now."""

    values: dict[str, Any] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)
    computed: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    keys: dict[str, str] = field(default_factory=dict)


def run_keyed(engine: Engine, store: TaskStore, fn: Callable[[Any], Any], items: Mapping[str, Any],
              fingerprint: str, config: Any, desc: str = "tasks") -> KeyedRun:
    """Run ``fn(items[unit])`` for every unit whose (unit, fingerprint, config) key has no stored result.

    Parameters
    ----------
    engine : Engine
        An entered engine.
    store : TaskStore
        Where results are kept; each finished task is saved as it completes.
    fn : callable
        Picklable function of one argument.
    items : mapping
        unit -> the task's argument.
    fingerprint : str
        The data's fingerprint.
    config : JSON-able
        Everything the results depend on besides the data (hashed with :func:`config_hash`).
    desc : str
        Progress label.

    Returns
    -------
    KeyedRun
        ``values`` and ``errors`` per unit (every unit of ``items`` is in exactly one of them),
        ``computed`` (ran now, in ``items`` order) and ``reused`` (from the store).
    """
    h = config_hash(config)
    run = KeyedRun(keys={u: task_key(u, fingerprint, h) for u in items})
    todo = []
    for u in items:
        try:
            run.values[u] = store.get(run.keys[u])
            run.reused.append(u)
        except KeyError:
            todo.append(u)
    if run.reused:
        _log.info("%s: %d of %d reused from %s", desc, len(run.reused), len(items), store.root)
    by_key = {run.keys[u]: u for u in todo}

    def save(o: Outcome) -> None:              # in the caller's process, as each task completes
        if o.ok:
            store.put(o.key, o.value, {"unit": by_key[o.key], "fingerprint": fingerprint, "config_hash": h})
        else:
            store.put_error(o.key, o.error or "")

    for o in engine.map(fn, [items[u] for u in todo], keys=[run.keys[u] for u in todo], desc=desc, on_done=save):
        u = by_key[o.key]
        run.computed.append(u)
        if o.ok:
            run.values[u] = o.value
        else:
            run.errors[u] = o.error or ""
    assert len(run.values) + len(run.errors) == len(items), "a unit was lost"   # every unit: a value or an error
    return run
