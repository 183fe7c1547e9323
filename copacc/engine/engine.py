"""The engine: many independent tasks on a Dask cluster (local or remote) or serially, none lost.

copacc's embarrassingly parallel work — one personal model per driver, one EventSet slice per
group of trips, the jobs of a sweep — goes through :class:`Engine`. ``backend="dask"`` runs the
tasks on a Dask distributed cluster: a :class:`distributed.LocalCluster` of ``n_workers`` worker
*processes* on this machine when ``address`` is null, or the scheduler at ``address``
(``tcp://host:8786``, started with ``dask scheduler`` / ``dask worker`` on the nodes, or by
dask-jobqueue / dask-kubernetes) — the same code either way. ``backend="serial"`` runs them in
this process, one after the other (the reference the engine is compared with).

Why Dask rather than Ray: the distributed scheduler is pure-Python wheels (no raylet or object
store reserving a share of RAM), a local cluster of 2 processes starts within seconds on a
2-core machine, futures carry our own keys, and a worker process that dies is replaced.

A task whose worker process dies (killed by the OS for memory, ``os._exit``, a segfault) is failed
at once (``KilledWorker``) unless ``allowed_failures`` > 0 asks the scheduler to re-run it on another
worker that many times first: a task that kills its worker usually kills the next one too, and Dask's
own default (``distributed.scheduler.allowed-failures: 3``) would take four workers down with it.
The setting is the scheduler's, so it applies to the local cluster the engine starts; a cluster at
``address`` keeps the value its scheduler was started with (``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=0
dask scheduler``), and the engine warns when that differs.

Every task ends as an :class:`Outcome`: its value, or the error text (the traceback of an
exception raised in the task, or the cluster's reason when its worker died). One failing task
never stops the others.

Examples
--------
>>> with Engine(backend="serial") as eng:
...     out = eng.map(lambda x: 10 // x, [1, 2, 0], keys=["a", "b", "c"], desc="demo")
>>> [(o.key, o.value, o.ok) for o in out]
[('a', 10, True), ('b', 5, True), ('c', None, False)]
>>> out[2].error.splitlines()[-1]
'ZeroDivisionError: integer division or modulo by zero'
"""

from __future__ import annotations

import contextlib
import logging
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Engine", "Outcome", "BACKENDS", "quiet_logger"]

_log = logging.getLogger("copacc.engine")

BACKENDS = ("serial", "dask")


@dataclass
class Outcome:
    """What one task gave: its ``value``, or ``error`` (text) when it failed."""

    key: str
    value: Any = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


@contextlib.contextmanager
def quiet_logger(name: str, level: int = logging.WARNING) -> Iterator[None]:
    """Logger ``name`` at ``level`` or above within the block. Dask's INFO lines (workers starting,
    connections) otherwise reach an app's console: distributed leaves its loggers to the root
    logger's handlers when it is imported after the app configured logging, as under Hydra."""
    logger = logging.getLogger(name)
    old = logger.level
    logger.setLevel(max(level, logger.getEffectiveLevel()))
    try:
        yield
    finally:
        logger.setLevel(old)


def _scheduler_allowed_failures(dask_scheduler: Any) -> int:
    """Run on the scheduler (``Client.run_on_scheduler``): its ``allowed_failures``."""
    return int(dask_scheduler.allowed_failures)


def _guarded(fn: Callable[[Any], Any], item: Any) -> tuple[bool, Any]:
    """Run ``fn(item)`` and return ``(True, value)`` or ``(False, traceback text)``: a task's
    exception is data, so a failed task does not cancel or hide the others."""
    try:
        return True, fn(item)
    except Exception:  # noqa: BLE001 - every failure is recorded with its traceback
        return False, traceback.format_exc()


class Engine:
    """Where independent tasks run: a Dask cluster or this process.

    Parameters
    ----------
    backend : {"dask", "serial"}
        ``"dask"``: a Dask distributed cluster; ``"serial"``: this process, in order.
    address : str or None
        Scheduler address of an existing cluster (``tcp://host:8786``); None starts a local cluster.
    n_workers : int
        Worker processes of the local cluster (ignored with ``address``).
    threads_per_worker : int
        Threads per local worker; 1 keeps BLAS / torch from oversubscribing the cores.
    memory_limit : str
        Per-worker memory limit of the local cluster (Dask's syntax, ``"auto"`` shares the RAM).
    progress : bool
        Show a progress bar over the tasks of :meth:`map`.
    allowed_failures : int
        How many times a task whose worker process died is re-run on another worker before it fails
        with ``KilledWorker`` (0: it is attempted once). The local cluster's scheduler gets it; a remote
        scheduler keeps its own (a warning says so when it differs).

    Notes
    -----
    Use it as a context manager: the local cluster is started on entry and shut down on exit
    (nothing keeps running). Tasks must be picklable (module-level functions and plain data).
    """

    def __init__(self, backend: str = "dask", address: str | None = None, n_workers: int = 2,
                 threads_per_worker: int = 1, memory_limit: str = "auto", progress: bool = True,
                 allowed_failures: int = 0, malloc_trim_threshold: int | None = None) -> None:
        self.backend = backend
        self.address = address
        self.n_workers = n_workers
        self.threads_per_worker = threads_per_worker
        self.memory_limit = memory_limit
        self.progress = progress
        self.allowed_failures = allowed_failures
        self.malloc_trim_threshold = malloc_trim_threshold

    # -- lifecycle ------------------------------------------------------------------------
    def _check(self) -> None:
        if self.backend not in BACKENDS:
            raise ValueError(f"config key 'engine.backend': {self.backend!r}, expected one of {list(BACKENDS)}")
        if not isinstance(self.n_workers, int) or self.n_workers < 1:
            raise ValueError(f"config key 'engine.n_workers': {self.n_workers!r}, expected an integer >= 1")
        if self.address is not None and not str(self.address).strip():
            raise ValueError("config key 'engine.address': empty; null starts a local cluster")
        if not isinstance(self.allowed_failures, int) or isinstance(self.allowed_failures, bool) \
                or self.allowed_failures < 0:
            raise ValueError(f"config key 'engine.allowed_failures': {self.allowed_failures!r}, expected an integer "
                             ">= 0 (the re-runs of a task whose worker died)")
        m = self.malloc_trim_threshold
        if m is not None and (not isinstance(m, int) or isinstance(m, bool) or m < 0):
            raise ValueError(f"config key 'engine.malloc_trim_threshold': {m!r}, expected null (glibc's adaptive "
                             "default) or an integer >= 0 (bytes)")

    def __enter__(self) -> Engine:
        self._check()
        self.client_ = None
        self.cluster_ = None
        self._quiet = contextlib.ExitStack()
        if self.backend == "dask":
            # imported first: importing distributed sets its loggers back to INFO
            from distributed import Client, LocalCluster
            self._quiet.enter_context(quiet_logger("distributed"))
            if self.address:
                self.client_ = Client(str(self.address), timeout="30s")
                _log.info("engine: Dask cluster at %s (%d workers)", self.address, len(self.client_.scheduler_info()["workers"]))
                self._check_remote_retries()
            else:
                import dask
                # the nannies read the variables they set before spawning a worker when they are made,
                # restarts included; None unsets Dask's 65536 (see malloc_trim_threshold)
                trim = None if self.malloc_trim_threshold is None else str(self.malloc_trim_threshold)
                with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": trim}):
                    self.cluster_ = LocalCluster(
                        n_workers=self.n_workers, threads_per_worker=self.threads_per_worker, processes=True,
                        memory_limit=self.memory_limit, dashboard_address=None, silence_logs=logging.ERROR,
                        scheduler_kwargs={"allowed_failures": self.allowed_failures})
                self.client_ = Client(self.cluster_)
                _log.info("engine: local Dask cluster, %d worker processes", self.n_workers)
        return self

    def _check_remote_retries(self) -> None:
        """Warn when the remote scheduler re-runs a task whose worker died another number of times than
        ``allowed_failures`` (the scheduler's setting; a client cannot change it)."""
        try:
            theirs = self.client_.run_on_scheduler(_scheduler_allowed_failures)
        except Exception as err:  # noqa: BLE001 - only for the warning
            _log.debug("engine: cannot read the scheduler's allowed-failures: %s", err)
            return
        if theirs != self.allowed_failures:
            _log.warning("engine: the scheduler at %s re-runs a task whose worker died %s time(s) "
                         "(distributed.scheduler.allowed-failures), not engine.allowed_failures=%d: set it where the "
                         "scheduler starts (DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=%d dask scheduler)",
                         self.address, theirs, self.allowed_failures, self.allowed_failures)

    def __exit__(self, *exc: Any) -> None:
        if getattr(self, "client_", None) is not None:
            self.client_.close()
        if getattr(self, "cluster_", None) is not None:
            self.cluster_.close()
        self.client_ = self.cluster_ = None
        if getattr(self, "_quiet", None) is not None:
            self._quiet.close()

    @property
    def n_slots(self) -> int:
        """How many tasks run at once."""
        if self.backend == "serial" or getattr(self, "client_", None) is None:
            return 1
        return max(1, sum(w.get("nthreads", 1) for w in self.client_.scheduler_info()["workers"].values()))

    # -- work -----------------------------------------------------------------------------
    def map(self, fn: Callable[[Any], Any], items: Sequence[Any], keys: Iterable[str] | None = None,
            desc: str = "tasks", on_done: Callable[[Outcome], None] | None = None) -> list[Outcome]:
        """Run ``fn(item)`` for every item; the outcomes in the order of ``items``.

        Parameters
        ----------
        fn : callable
            A picklable function of one argument.
        items : sequence
            The tasks' arguments.
        keys : iterable of str, optional
            One unique name per item (default ``"0"``, ``"1"``, ...): the outcome's key and, on Dask,
            part of the future's key, so the dashboard shows what runs.
        desc : str
            Label of the progress bar and the log lines.
        on_done : callable, optional
            Called in this process with each outcome as it completes (e.g. to save it at once, so a
            crash of the caller loses no finished task).

        Returns
        -------
        list of Outcome
        """
        from tqdm.auto import tqdm

        if getattr(self, "client_", "missing") == "missing" and self.backend == "dask":
            raise RuntimeError("Engine.map outside `with Engine(...)`: the cluster is not started")
        keys = [str(i) for i in range(len(items))] if keys is None else [str(k) for k in keys]
        if len(keys) != len(items) or len(set(keys)) != len(keys):
            raise ValueError(f"{desc}: {len(items)} items need as many unique keys, got {len(keys)} "
                             f"({len(set(keys))} unique)")
        out: dict[str, Outcome] = {}
        bar = tqdm(total=len(items), desc=desc, unit="task", disable=not self.progress)

        def done(o: Outcome) -> None:
            out[o.key] = o
            if not o.ok:
                _log.warning("%s: task %s failed: %s", desc, o.key, o.error.strip().splitlines()[-1])
            if on_done is not None:
                on_done(o)
            bar.update(1)

        try:
            if self.backend == "serial" or not items:
                for k, it in zip(keys, items):
                    ok, v = _guarded(fn, it)
                    done(Outcome(k, v if ok else None, None if ok else v))
            else:
                from distributed import as_completed
                # at most one task per worker slot in flight: a task queued behind one that kills its
                # worker would otherwise be counted as a suspect too and fail with it (KilledWorker)
                pending = iter(zip(keys, items))
                futs: dict[Any, str] = {}
                ac = as_completed()

                def submit_next() -> None:
                    nxt = next(pending, None)
                    if nxt is not None:
                        f = self.client_.submit(_guarded, fn, nxt[1], key=f"{desc}-{nxt[0]}", pure=False)
                        futs[f] = nxt[0]
                        ac.add(f)

                for _ in range(self.n_slots):
                    submit_next()
                for fut in ac:
                    k = futs.pop(fut)
                    try:
                        ok, v = fut.result()
                    except Exception as err:  # noqa: BLE001 - the worker died (KilledWorker) or the task could not be sent
                        ok, v = False, f"{type(err).__name__}: {err}"
                    done(Outcome(k, v if ok else None, None if ok else v))
                    fut.release()
                    submit_next()
        finally:
            bar.close()
        return [out[k] for k in keys]
