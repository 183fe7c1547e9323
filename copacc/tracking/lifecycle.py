"""How runs end: signals end a run KILLED, every run knows its process, runs whose process died are found.

* :func:`process_tag` — ``<host>:<boot id>:<pid>:<process start>``, the tag ``copacc.process`` that
  :func:`copacc.tracking.start_run` and :func:`copacc.tracking.create_run` put on every run: enough to
  tell later, on the same machine, whether the process that owns a RUNNING run still exists (a
  reused pid has another start time; a reboot another boot id).
* :func:`process_alive` — True / False for a tag of this machine, None for another machine's.
* :func:`signals_as_exceptions` — inside it, SIGTERM (what ``timeout``, ``kill`` and job schedulers
  send) raises :class:`RunTerminated`, which :func:`copacc.tracking.start_run` ends as ``KILLED`` with
  the tag ``killed_by=SIGTERM``; SIGINT (Ctrl-C) raises ``KeyboardInterrupt`` as usual and ends the run
  ``KILLED`` with ``killed_by=SIGINT``.
* :func:`fail_pending_models` — a run that did not finish leaves no logged model ``PENDING``.
* :func:`stale_runs` / :func:`mark_killed` — RUNNING runs whose process is gone (``kill -9``, a dead
  worker, a power cut), and ending them ``KILLED`` with the reason (``copacc.cli.runs``).

Examples
--------
>>> host, boot, pid, start = process_tag().split(":")
>>> int(pid) == os.getpid(), process_alive(process_tag())
(True, True)
>>> process_alive(f"{host}:{boot}:{pid}:{int(start or 0) + 1}")   # same pid, another process
False
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import threading
from collections.abc import Iterator, Sequence
from functools import lru_cache
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["TAG_PROCESS", "TAG_KILLED_BY", "RunTerminated", "process_tag", "process_alive", "signals_as_exceptions",
           "received_signal", "fail_pending_models", "stale_runs", "mark_killed"]

TAG_PROCESS = "copacc.process"
TAG_KILLED_BY = "killed_by"
_received: list[str] = []        # signals turned into RunTerminated in this process


class RunTerminated(BaseException):
    """SIGTERM (or another signal) arrived: the run in progress ends ``KILLED`` (a ``BaseException``,
    like ``KeyboardInterrupt``, so that no ``except Exception`` swallows it)."""

    run_status = "KILLED"

    def __init__(self, signum: int) -> None:
        self.signal = signal.Signals(signum).name
        super().__init__(f"terminated by {self.signal}")


@lru_cache(maxsize=1)
def _boot_id() -> str:
    try:
        with open("/proc/sys/kernel/random/boot_id") as fh:
            return fh.read().strip()
    except OSError:
        return ""


def _start_ticks(pid: int) -> str | None:
    """The process's start time since boot (``/proc/<pid>/stat`` field 22); "" where /proc is missing,
    None if there is no such process."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            stat = fh.read()
    except FileNotFoundError:
        return None
    except OSError:
        return ""
    return stat.rsplit(")", 1)[1].split()[19]     # fields after the command name; 22nd overall


def process_tag(pid: int | None = None) -> str:
    """``<host>:<boot id>:<pid>:<start>`` of this process (or of ``pid`` on this machine)."""
    pid = os.getpid() if pid is None else int(pid)
    return f"{socket.gethostname()}:{_boot_id()}:{pid}:{_start_ticks(pid) or ''}"


def process_alive(tag: str | None) -> bool | None:
    """Whether the process named by a :func:`process_tag` still runs (None: another machine, or no tag)."""
    if not tag or tag.count(":") < 3:
        return None
    host, boot, pid, start = tag.rsplit(":", 3)
    if host != socket.gethostname():
        return None
    if boot and _boot_id() and boot != _boot_id():
        return False
    now = _start_ticks(int(pid))
    if now is None:
        return False
    if now == "" or not start:       # no /proc: the pid exists, no way to tell reuse
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
    return now == start


@contextlib.contextmanager
def signals_as_exceptions(signums: Sequence[int] = (signal.SIGTERM,)) -> Iterator[None]:
    """Within the block, the given signals raise :class:`RunTerminated` (previous handlers restored after).

    Outside the main thread (where Python cannot set handlers) the block runs unchanged.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum: int, frame: Any) -> None:
        _received.append(signal.Signals(signum).name)
        raise RunTerminated(signum)

    old = {s: signal.signal(s, _raise) for s in signums}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def received_signal() -> str | None:
    """The last signal :func:`signals_as_exceptions` turned into an exception in this process (None: none)."""
    return _received[-1] if _received else None


def fail_pending_models(run_id: str) -> int:
    """Finalize the run's logged models still ``PENDING`` as ``FAILED``; returns how many."""
    from mlflow.entities import LoggedModelStatus

    from copacc.tracking.runs import _client
    client = _client()
    run = client.get_run(run_id)
    models = client.search_logged_models(experiment_ids=[run.info.experiment_id],
                                         filter_string=f"source_run_id = '{run_id}'")
    n = 0
    for m in models:
        if m.status == LoggedModelStatus.PENDING:
            client.finalize_logged_model(m.model_id, LoggedModelStatus.FAILED)
            n += 1
    return n


def stale_runs(experiments: Sequence[str] | None = None) -> pd.DataFrame:
    """RUNNING runs of the store (of ``experiments``, default all) and whether their process lives.

    Columns: ``run_id``, ``experiment``, ``run_name``, ``process``, ``alive`` (True / False / None:
    another machine or a run without the tag), ``start_time``.
    """
    import pandas as pd

    from copacc.tracking.runs import _client
    client = _client()
    exps = client.search_experiments()
    if experiments is not None:
        want = set(experiments)
        unknown = want - {e.name for e in exps}
        if unknown:
            raise ValueError(f"no MLflow experiment named {sorted(unknown)} in this store")
        exps = [e for e in exps if e.name in want]
    rows = []
    if exps:
        for r in client.search_runs([e.experiment_id for e in exps], filter_string="attributes.status = 'RUNNING'",
                                    max_results=50000):
            tag = r.data.tags.get(TAG_PROCESS)
            rows.append({"run_id": r.info.run_id, "experiment": next(e.name for e in exps
                                                                     if e.experiment_id == r.info.experiment_id),
                         "run_name": r.info.run_name, "process": tag, "alive": process_alive(tag),
                         "start_time": pd.Timestamp(r.info.start_time, unit="ms")})
    return pd.DataFrame(rows, columns=["run_id", "experiment", "run_name", "process", "alive", "start_time"])


def mark_killed(run_ids: Sequence[str], reason: str) -> None:
    """End RUNNING runs ``KILLED`` with ``error=<reason>`` (and their pending logged models FAILED)."""
    from copacc.tracking.runs import _client
    from copacc.tracking.store import TAG_ERROR
    client = _client()
    for rid in run_ids:
        if client.get_run(rid).info.status != "RUNNING":
            continue
        client.set_tag(rid, TAG_ERROR, reason)
        client.set_tag(rid, TAG_KILLED_BY, "process gone")
        fail_pending_models(rid)
        client.set_terminated(rid, "KILLED")
