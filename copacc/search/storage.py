"""The persistent study of a search: storage, heartbeats, stale trials, creation and loading.

The study lives in an RDB storage (default ``sqlite:///<mlruns store>/optuna.db``,
:func:`default_storage_url`; any RDB URL in ``hparams_search.storage``), so an interrupted search
resumes and several workers share it.

A trial left RUNNING by a dead process (SIGKILL, OOM, lost node) is found by Optuna's heartbeat:
every running trial's worker writes a heartbeat every ``heartbeat_interval`` s, and a RUNNING trial
whose heartbeat is older than ``grace_period`` s is failed (``optuna.storages.fail_stale_trials``)
and re-queued with the same parameters up to ``max_retry`` times (Optuna's retry callback, wrapped
in :class:`StaleTrialCallback` so that the search can record the failure). This stays correct when
workers share the study: a worker never fails a trial another live worker is running. Failing
every RUNNING trial at start (:func:`fail_running_trials`) is right only for a single worker,
``hparams_search.exclusive=true``.

Examples
--------
>>> safe_url("postgresql://user:secret@db/optuna")
'postgresql://user:***@db/optuna'
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from copacc.locks import file_lock
from copacc.search.space import NODE, SearchConfigError

__all__ = [
    "FINISHED", "default_storage_url", "safe_url", "file_lock", "StaleTrialCallback", "make_storage",
    "create_study", "check_study", "fail_running_trials", "trial_counts",
]

_log = logging.getLogger("copacc.search")

#: the states of a finished trial (what ``n_trials`` counts).
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)


def default_storage_url() -> str:
    """``sqlite:///<mlruns store>/optuna.db`` (the store of :func:`copacc.tracking.store_dir`)."""
    from copacc import tracking
    return f"sqlite:///{(tracking.store_dir() / 'optuna.db').as_posix()}"


def safe_url(url: str) -> str:
    """``url`` with its password (and query-string secrets) masked, for display: the one masking rule of
    :func:`copacc.tracking.secrets.mask_credentials`."""
    from copacc.tracking.secrets import mask_credentials
    return mask_credentials(url)


class StaleTrialCallback:
    """The storage's callback for a trial failed for lack of heartbeat: re-queue it, then tell the search.

    Parameters
    ----------
    retry : callable
        ``retry(study, trial)``, Optuna's retry callback (re-queues the trial with its parameters).

    Attributes
    ----------
    on_stale : callable or None
        ``on_stale(trial)``, called after the retry (the search records the failure in MLflow);
        its errors are logged, never raised.
    """

    def __init__(self, retry: Callable[[optuna.Study, FrozenTrial], None]) -> None:
        self.retry = retry
        self.on_stale: Callable[[FrozenTrial], None] | None = None

    def __call__(self, study: optuna.Study, trial: FrozenTrial) -> None:
        _log.warning("trial %d was RUNNING without heartbeat (its worker died): marked FAIL and re-queued with "
                     "the same parameters (if retries are left)", trial.number)
        self.retry(study, trial)
        if self.on_stale is not None:
            try:
                self.on_stale(trial)
            except Exception:  # noqa: BLE001 - bookkeeping only
                _log.exception("trial %d: could not record its failure in MLflow", trial.number)


def make_storage(url: str, heartbeat_interval: int, grace_period: int,
                 max_retry: int | None) -> tuple[optuna.storages.BaseStorage, StaleTrialCallback]:
    """An RDB storage with heartbeats; stale trials are failed, re-queued and passed to the callback."""
    from optuna.storages import RDBStorage
    retry_cls = getattr(optuna.storages, "RetryHeartbeatStaleTrialCallback", None) \
        or optuna.storages.RetryFailedTrialCallback   # Optuna < 4.9
    cb_kw = ("heartbeat_stale_trial_callback" if "heartbeat_stale_trial_callback"
             in inspect.signature(RDBStorage).parameters else "failed_trial_callback")
    callback = StaleTrialCallback(retry_cls(max_retry=max_retry))
    engine_kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        storage = RDBStorage(url, engine_kwargs=engine_kwargs, heartbeat_interval=int(heartbeat_interval),
                             grace_period=int(grace_period), **{cb_kw: callback})
    return storage, callback


def create_study(url: str, study_name: str, direction: str, *,
                 sampler: Callable[[], optuna.samplers.BaseSampler],
                 pruner: Callable[[], optuna.pruners.BasePruner], heartbeat_interval: int, grace_period: int,
                 max_retry: int | None) -> tuple[optuna.Study, StaleTrialCallback]:
    """Open the storage and create or load the study, safe when several workers start at once.

    The first connection to a new database creates its tables (and stamps the schema version);
    concurrent first connections can collide. For SQLite the opening runs under a file lock
    beside the database; for any storage a collision is retried.

    Parameters
    ----------
    url : str
        The storage URL.
    study_name, direction : str
    sampler, pruner : callable
        Build the study's sampler and pruner (called for each attempt).
    heartbeat_interval, grace_period, max_retry : int
        See :func:`make_storage`.

    Returns
    -------
    (optuna.Study, StaleTrialCallback)
    """
    import sqlalchemy.exc

    lock_file: Path | None = None
    if url.startswith("sqlite:///") and ":memory:" not in url:
        db = Path(url[len("sqlite:///"):]).expanduser()
        db.parent.mkdir(parents=True, exist_ok=True)
        lock_file = db.with_name(db.name + ".lock")
    for attempt in range(5):
        try:
            with file_lock(lock_file) if lock_file else contextlib.nullcontext():
                storage, stale = make_storage(url, heartbeat_interval, grace_period, max_retry)
                study = optuna.create_study(study_name=study_name, storage=storage, sampler=sampler(),
                                            pruner=pruner(), direction=direction, load_if_exists=True)
                return study, stale
        except (sqlalchemy.exc.OperationalError, sqlalchemy.exc.IntegrityError) as err:
            if attempt == 4:
                raise
            _log.warning("opening the study storage collided with another process (%s); retrying",
                         type(err).__name__)
            time.sleep(0.5 * (attempt + 1))
    raise AssertionError("unreachable")  # pragma: no cover


def check_study(study: optuna.Study, *, url: str, direction: str, metric: str, experiment: str,
                base_overrides: Sequence[str], space_name: str) -> None:
    """Check that a loaded study is this search's (direction, metric, MLflow experiment); record them.

    A new study gets the user attributes ``metric``, ``mlflow_experiment``, ``base_overrides`` and
    ``hparams_search``; a study started with other base overrides only gets a warning.

    Raises
    ------
    SearchConfigError
        When the study was created for another direction, metric or experiment.
    """
    name = study.study_name
    if study.direction.name.lower() != direction:
        raise SearchConfigError(f"study {name!r} in {safe_url(url)} was created to "
                                f"{study.direction.name.lower()}, this search space says {direction}: "
                                f"use another {NODE}.study_name")
    attrs = study.user_attrs
    if attrs.get("metric", metric) != metric:
        raise SearchConfigError(f"study {name!r} optimises {attrs['metric']}, this search space "
                                f"says {metric}: use another {NODE}.study_name")
    if attrs.get("mlflow_experiment", experiment) != experiment:
        exp = attrs["mlflow_experiment"]
        raise SearchConfigError(f"study {name!r} logs to the MLflow experiment {exp!r}; pass "
                                f"experiment_name={exp} or use another {NODE}.study_name")
    if "base_overrides" in attrs and list(attrs["base_overrides"]) != list(base_overrides):
        _log.warning("study %s was started with the overrides %s; this command has %s — new trials use this "
                     "command's (the best experiment file uses the best trial's own)", name,
                     attrs["base_overrides"], base_overrides)
    for k, v in (("metric", metric), ("mlflow_experiment", experiment),
                 ("base_overrides", base_overrides), ("hparams_search", space_name)):
        if k not in attrs:
            study.set_user_attr(k, v)


def fail_running_trials(study: optuna.Study, callback: StaleTrialCallback,
                        record: Callable[[FrozenTrial, str], Any]) -> None:
    """``exclusive``: fail (and re-queue) every RUNNING trial, for a study no other worker uses.

    ``record(trial, why)`` is called for each (the search ends the trial's MLflow run).
    """
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL, skip_if_finished=True)
        _log.warning("trial %d was left RUNNING: marked FAIL (exclusive=true)", t.number)
        callback.retry(study, study.get_trials(deepcopy=True)[t.number])
        record(study.get_trials(deepcopy=True)[t.number],
               "left RUNNING by an earlier process (exclusive=true); re-queued")


def trial_counts(study: optuna.Study) -> dict[str, int]:
    """The number of trials in each state (``TrialState`` names) and ``finished`` (COMPLETE + PRUNED)."""
    out = {s.name: 0 for s in TrialState}
    for t in study.get_trials(deepcopy=False):
        out[t.state.name] += 1
    out["finished"] = sum(out[st.name] for st in FINISHED)
    return out
