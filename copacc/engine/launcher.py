"""Hydra launcher: every job of a ``--multirun`` sweep on a Dask cluster (:class:`DaskLauncher`).

``python -m copacc.cli.train --multirun model=a,b seed=0,1 hydra/launcher=dask`` runs the sweep's
jobs on a :class:`distributed.LocalCluster` of ``n_workers`` worker processes when
``hydra.launcher.address`` is null, or on the cluster whose scheduler is at ``address``
(``tcp://host:8786``): the same sweep on this machine or on many nodes, by one config value. The
config is ``conf/hydra/launcher/dask.yaml``.

How a job reaches a worker
--------------------------
1. :meth:`DaskLauncher.launch` starts (or connects to) the cluster with :class:`copacc.engine.Engine`
   and closes it when the batch is done (or interrupted): nothing keeps running.
2. The launching process composes each job's config (Hydra's ``load_sweep_config``, the config the
   sweeper validated), so ``hydra.runtime.cwd``, ``hydra.job.env_copy`` and the cached values of the
   root config (``${now:}``, the sweep id) are the launching process's, wherever the job runs. A job
   whose config cannot be composed comes back FAILED without being sent.
3. The job — its config, Hydra's context (config loader, callbacks), the task function and Hydra's
   global state (``Singleton.get_state()``) — travels as the argument of one Dask task (pickled; the
   task function by value, with cloudpickle, as its module-level name is Hydra's wrapper of it). Jobs
   are submitted **at most one per worker process** at a time: Hydra's job state (``HydraConfig``,
   logging, the working directory) is per process, so a process runs one job at a time (a lock
   also holds with multi-threaded workers), and a worker that dies takes only its own job with it.
4. On the worker, :func:`run_on_worker` restores Hydra's state, moves to the launching process's
   working directory when that folder exists there (a shared file system; a local cluster already
   runs in it) and calls Hydra's ``run_job``, which runs the job's callbacks and returns a
   ``JobReturn``: COMPLETED with the task's value, or FAILED with the exception the task raised.
5. The ``JobReturn`` comes back with the worker's traceback as the exception's ``__cause__``
   (:class:`RemoteTraceback`). A value that could not travel back, a task whose worker died (Dask's
   ``KilledWorker``, after ``hydra.launcher.allowed_failures`` re-runs on other workers, 0 by default) or
   that was cancelled also comes back as a FAILED ``JobReturn``, with a :class:`JobLostError` saying
   what happened: :meth:`~DaskLauncher.launch` returns one ``JobReturn`` per job, in order, always.
   A job whose worker died is attempted once (``hydra.launcher.allowed_failures: 0``): set it to ``n``
   to have the scheduler re-run it on another worker up to ``n`` times first.

On a remote cluster the workers need copacc installed (the same version) and the data, sweep folder
and tracking store reachable: set ``tracking_uri`` to a shared store (a relative ``./mlruns`` would
be each node's own), and run the sweep from a folder the nodes share (or give absolute paths).
A job's console output is in its worker's log there; the launching process logs one line per job.

Hydra accepts launchers only from its ``hydra_plugins`` namespace package (``Plugins._instantiate``
checks the ``_target_`` prefix and that the class was found by scanning that package), so the
``_target_`` is the thin subclass ``hydra_plugins.copacc_dask_launcher.dask_launcher.DaskLauncher``.

Examples
--------
>>> DaskLauncher(n_workers=3).n_workers
3
>>> DaskLauncher(n_workers=0)
Traceback (most recent call last):
...
ValueError: config key 'hydra.launcher.n_workers': 0, expected an integer >= 1
"""

from __future__ import annotations

import contextlib
import logging
import os
import pickle
import secrets
import threading
import traceback
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cloudpickle
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, run_job, setup_globals
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf, open_dict

__all__ = ["DaskLauncher", "JobLostError", "RemoteTraceback", "run_on_worker"]

_log = logging.getLogger("copacc.engine.launcher")

#: seconds between looks at the cluster's size while jobs run (workers joining an adaptive cluster get jobs)
_POLL_S = 2.0
#: one Hydra job at a time in a process (Hydra's job state is process-global)
_JOB_LOCK = threading.Lock()


class JobLostError(RuntimeError):
    """A job that did not come back from the cluster: its worker died, it was cancelled, or its result
    could not be sent or received."""


class RemoteTraceback(Exception):
    """The traceback of a job's exception on its worker (set as the exception's ``__cause__``)."""

    def __init__(self, tb: str) -> None:
        super().__init__(tb)
        self.tb = tb

    def __str__(self) -> str:
        return f"\n\"\"\"\n{self.tb}\"\"\""


@dataclass(frozen=True)
class _Job:
    """Everything a worker needs to run one job of the sweep."""

    num: int
    overrides: tuple[str, ...]
    config: DictConfig
    hydra_context: HydraContext
    task_function: TaskFunction
    singleton_state: dict[str, Any]


@contextlib.contextmanager
def _working_dir(path: str | None) -> Iterator[None]:
    """Run in ``path`` (the launching process's working directory) if it exists here; back after."""
    old = os.getcwd()
    move = bool(path) and os.path.isdir(path) and os.path.realpath(path) != os.path.realpath(old)
    if path and not os.path.isdir(path):
        _log.warning("the sweep's working directory %s does not exist on this worker: the job runs in %s "
                     "(relative paths resolve there)", path, old)
    if move:
        os.chdir(path)
    try:
        yield
    finally:
        if move:
            os.chdir(old)


def _failed(overrides: Sequence[str], err: BaseException) -> JobReturn:
    """A FAILED ``JobReturn`` carrying ``err``, as Hydra's ``run_job`` makes for a task that raised."""
    ret = JobReturn(overrides=list(overrides), status=JobStatus.FAILED)
    ret.return_value = err
    return ret


def _travels(value: Any) -> bool:
    """Whether ``value`` survives the trip back to the launching process (pickled, then unpickled)."""
    try:
        pickle.loads(cloudpickle.dumps(value))
    except Exception:  # noqa: BLE001 - any failure to pickle or unpickle: the value cannot travel
        return False
    return True


def _portable(ret: JobReturn) -> tuple[JobReturn, str | None]:
    """``ret`` made safe to send back, and the traceback text of a failed job's exception.

    Pickling drops an exception's traceback (sent as text instead); a value or exception that cannot be
    pickled and unpickled is replaced by a :class:`JobLostError` that names it.
    """
    value = ret._return_value
    tb = None
    if ret.status == JobStatus.FAILED and isinstance(value, BaseException):
        tb = "".join(traceback.format_exception(value))
    if not _travels(value):
        what = f"{type(value).__name__}: {value}" if isinstance(value, BaseException) else f"a {type(value).__name__}"
        ret.status = JobStatus.FAILED
        ret.return_value = JobLostError(f"job {ret.overrides}: its result ({what}) cannot be sent back from the "
                                        "worker (not picklable)")
    return ret, tb


def run_on_worker(job: _Job) -> tuple[JobReturn, str | None]:
    """Run one job of the sweep in this (worker) process: Hydra's ``run_job`` with the launcher's state.

    Parameters
    ----------
    job : _Job
        The job's composed config, Hydra's context, the task function and Hydra's global state.

    Returns
    -------
    (JobReturn, str or None)
        The job's return (FAILED with the exception if the task — or Hydra around it — raised) and, for
        a failed job, the traceback text.
    """
    with _JOB_LOCK:
        try:
            with _working_dir(OmegaConf.select(job.config, "hydra.runtime.cwd")):
                setup_globals()
                Singleton.set_state(job.singleton_state)
                ret = run_job(hydra_context=job.hydra_context, config=job.config, task_function=job.task_function,
                              job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
        except Exception as err:  # noqa: BLE001 - Hydra's own steps (output folder, callbacks) failed: the job failed
            ret = _failed(job.overrides, err)
    return _portable(ret)


class DaskLauncher(Launcher):
    """Launch a sweep's jobs on a Dask cluster (see the module docstring).

    Parameters
    ----------
    address : str or None
        Scheduler of an existing cluster (``tcp://host:8786``); None starts a local cluster per batch.
    n_workers : int
        Worker processes of the local cluster (ignored with ``address``): at most this many jobs at once.
    threads_per_worker : int
        Threads per local worker process. A process runs one job at a time; 1 keeps the jobs' BLAS /
        torch threads from oversubscribing the cores.
    memory_limit : str
        Per-worker memory limit of the local cluster (Dask's syntax; ``"auto"`` shares the RAM). A worker
        over it is restarted and its job comes back FAILED (``KilledWorker``).
    allowed_failures : int
        How many times a job whose worker process died is re-run on another worker before it comes back
        FAILED (0: attempted once); the local cluster's scheduler gets it (:class:`copacc.engine.Engine`).
    """

    def __init__(self, address: str | None = None, n_workers: int = 2, threads_per_worker: int = 1,
                 memory_limit: str = "auto", allowed_failures: int = 0) -> None:
        for key, v, lo in (("n_workers", n_workers, 1), ("threads_per_worker", threads_per_worker, 1),
                           ("allowed_failures", allowed_failures, 0)):
            if not isinstance(v, int) or isinstance(v, bool) or v < lo:
                raise ValueError(f"config key 'hydra.launcher.{key}': {v!r}, expected an integer >= {lo}")
        self.address = address
        self.n_workers = n_workers
        self.threads_per_worker = threads_per_worker
        self.memory_limit = memory_limit
        self.allowed_failures = allowed_failures
        self.config: DictConfig | None = None
        self.task_function: TaskFunction | None = None
        self.hydra_context: HydraContext | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        """Keep what :meth:`launch` needs (called by Hydra once, before the first batch)."""
        self.config = config
        self.task_function = task_function
        self.hydra_context = hydra_context

    def _compose(self, num: int, overrides: Sequence[str]) -> DictConfig:
        """The config of job ``num``, composed here as Hydra's basic launcher does."""
        assert self.config is not None and self.hydra_context is not None
        cfg = self.hydra_context.config_loader.load_sweep_config(self.config, list(overrides))
        with open_dict(cfg):
            cfg.hydra.job.id = f"{cfg.hydra.job.name}_{num}"
            cfg.hydra.job.num = num
        return cfg

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        """Run one batch of jobs on the cluster; one ``JobReturn`` per job, in the order given.

        Parameters
        ----------
        job_overrides : sequence of sequence of str
            The overrides of each job.
        initial_job_idx : int
            The number (``hydra.job.num``) of the batch's first job.

        Returns
        -------
        list of JobReturn
            COMPLETED with the task's value, or FAILED with its exception (or a :class:`JobLostError`).
        """
        import distributed  # noqa: F401 - imported before _quiet: importing it sets its loggers' levels

        from copacc.engine.engine import Engine

        if self.config is None or self.hydra_context is None or self.task_function is None:
            raise RuntimeError("DaskLauncher.launch before setup(): Hydra sets the launcher up first")
        setup_globals()
        configure_log(self.config.hydra.hydra_logging, self.config.hydra.verbose)
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        where = self.address or f"a local Dask cluster of {self.n_workers} worker process(es)"
        _log.info("Dask launcher: %d job(s) on %s, sweep output dir: %s", len(job_overrides), where, sweep_dir)
        out: dict[int, JobReturn] = {}
        jobs: list[_Job] = []
        state = Singleton.get_state()
        for i, overrides in enumerate(job_overrides):
            num = initial_job_idx + i
            _log.debug("\t#%d : %s", num, " ".join(filter_overrides(overrides)))    # the app prints its own job lines
            try:
                cfg = self._compose(num, overrides)
            except Exception as err:  # noqa: BLE001 - this job's config does not compose: it fails, the others run
                _log.error("job #%d: its config does not compose: %s: %s", num, type(err).__name__, err)
                out[num] = _failed(overrides, err)
                continue
            jobs.append(_Job(num, tuple(overrides), cfg, self.hydra_context, self.task_function, state))
        if jobs:
            with Engine(backend="dask", address=self.address, n_workers=self.n_workers,
                           threads_per_worker=self.threads_per_worker, memory_limit=self.memory_limit,
                           progress=False, allowed_failures=self.allowed_failures) as eng:
                out.update(_run_all(eng.client_, jobs, str(self.config.hydra.job.name)))
        return [out[initial_job_idx + i] for i in range(len(job_overrides))]


def _collect(fut: Any, job: _Job) -> JobReturn:
    """The ``JobReturn`` of a finished future; a FAILED one if the job did not come back."""
    try:
        ret, tb = fut.result()
    except Exception as err:  # noqa: BLE001 - KilledWorker, cancelled, lost connection, unpicklable task: the job is lost
        lost = JobLostError(f"job #{job.num} ({' '.join(job.overrides)}) did not come back from the Dask cluster: "
                            f"{type(err).__name__}: {err}")
        lost.__cause__ = err
        _log.error("job #%d LOST: %s", job.num, lost)
        return _failed(job.overrides, lost)
    if tb is not None:
        ret._return_value.__cause__ = RemoteTraceback(tb)
        _log.warning("job #%d FAILED: %s: %s", job.num, type(ret._return_value).__name__, ret._return_value)
    else:      # the job returned; how it went is the app's to say (copacc's train prints one line per job)
        _log.debug("job #%d %s", job.num, ret.status.name)
    return ret


def _run_all(client: Any, jobs: list[_Job], name: str) -> dict[int, JobReturn]:
    """Run ``jobs`` through ``client``, at most one per worker process at a time; their returns by number."""
    from distributed import wait

    token = secrets.token_hex(4)           # keys unique on a shared scheduler
    todo = deque(jobs)
    running: dict[Any, _Job] = {}
    out: dict[int, JobReturn] = {}
    try:
        while todo or running:
            slots = max(1, len(client.nthreads()))      # worker processes now (an adaptive cluster grows)
            while todo and len(running) < slots:
                job = todo.popleft()
                try:
                    fut = client.submit(run_on_worker, job, key=f"{name}-job-{job.num}-{token}", pure=False)
                except Exception as err:  # noqa: BLE001 - the job cannot be sent (not picklable): it fails, the others run
                    out[job.num] = _failed(job.overrides, JobLostError(
                        f"job #{job.num} could not be sent to the Dask cluster: {type(err).__name__}: {err}"))
                    continue
                running[fut] = job
            if not running:
                continue
            try:
                done, _ = wait(list(running), timeout=_POLL_S, return_when="FIRST_COMPLETED")
            except TimeoutError:
                continue
            for fut in done:
                job = running.pop(fut)
                out[job.num] = _collect(fut, job)
                fut.release()
    except BaseException:
        # interrupted (SIGINT / SIGTERM of the sweep): the cluster forgets the jobs; a local cluster then closes
        client.cancel(list(running))
        raise
    return out
