"""The persistent study of a search: storage, heartbeats, stale trials, creation and loading.

The study lives in an RDB storage (default ``sqlite:///<mlruns store>/optuna.db``,
:func:`default_storage_url`; any RDB URL in ``hparams_search.storage``), so an interrupted search
resumes and several workers share it — also workers that start at the same instant on a new
database, on one machine or many: :func:`create_study` has the first create the tables under a lock
of the database (:mod:`copacc.tracking.dblock`) while the others wait.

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

import inspect
import logging
import random
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import optuna
from optuna.trial import FrozenTrial, TrialState

from copacc.locks import file_lock
from copacc.search.space import NODE, SearchConfigError
from copacc.tracking.dblock import database_lock, sqlite_path

__all__ = [
    "FINISHED", "OPEN_LOCK", "OPEN_ATTEMPTS", "default_storage_url", "safe_url", "file_lock", "StaleTrialCallback",
    "make_storage", "is_collision", "schema_ready", "create_study", "check_study", "fail_running_trials", "trial_counts",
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
    """An RDB storage with heartbeats; stale trials are failed, re-queued and passed to the callback.

    Its construction is the first connection: it creates the tables of a new database (see
    :func:`create_study`, which serialises it).
    """
    from optuna.storages import RDBStorage
    retry_cls = getattr(optuna.storages, "RetryHeartbeatStaleTrialCallback", None) \
        or optuna.storages.RetryFailedTrialCallback   # Optuna < 4.9
    cb_kw = ("heartbeat_stale_trial_callback" if "heartbeat_stale_trial_callback"
             in inspect.signature(RDBStorage).parameters else "failed_trial_callback")
    engine_kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        callback = StaleTrialCallback(retry_cls(max_retry=max_retry))
        storage = RDBStorage(url, engine_kwargs=engine_kwargs, heartbeat_interval=int(heartbeat_interval),
                             grace_period=int(grace_period), **{cb_kw: callback})
    return storage, callback


#: the SQLSTATEs of a concurrent creation: duplicate_table, duplicate_object, unique_violation
_DUPLICATE_SQLSTATES = ("42P07", "42710", "23505")
#: the words of a concurrent creation in a driver's message (SQLite, MySQL, PostgreSQL)
_DUPLICATE_WORDS = ("already exists", "duplicate key", "duplicate entry", "unique constraint")


def is_collision(err: BaseException) -> bool:
    """Whether ``err`` is another process creating the same schema, row or study at the same time.

    ``OperationalError`` (SQLite's "database is locked", a dropped connection) and ``IntegrityError``
    always are; a ``ProgrammingError`` is when the database says the object already exists
    (PostgreSQL's ``DuplicateTable`` / ``DuplicateObject``: the loser of two ``CREATE TABLE``); Optuna's
    ``StorageInternalError`` is when its cause is.

    Examples
    --------
    >>> import sqlalchemy.exc
    >>> is_collision(sqlalchemy.exc.ProgrammingError("CREATE TABLE studies", {}, Exception('relation "studies" already exists')))
    True
    >>> is_collision(sqlalchemy.exc.ProgrammingError("CREATE TABLE studies", {}, Exception("permission denied")))
    False
    """
    import sqlalchemy.exc
    if isinstance(err, optuna.exceptions.StorageInternalError):
        return err.__cause__ is not None and is_collision(err.__cause__)
    if isinstance(err, (sqlalchemy.exc.OperationalError, sqlalchemy.exc.IntegrityError)):
        return True
    if isinstance(err, sqlalchemy.exc.ProgrammingError):
        orig = err.orig
        state = getattr(orig, "pgcode", None) or getattr(orig, "sqlstate", None)
        return state in _DUPLICATE_SQLSTATES or any(w in str(orig).lower() for w in _DUPLICATE_WORDS)
    return False


#: the name of the lock under which the first worker creates the storage's tables
#: (:func:`copacc.tracking.dblock.database_lock`)
OPEN_LOCK = "copacc.optuna.open"
#: attempts of :func:`create_study` when it collides with a process that does not take the lock
OPEN_ATTEMPTS = 6


def schema_ready(url: str) -> bool:
    """Whether the Optuna tables at ``url`` are complete: their last step, the schema's version stamp
    (Alembic's ``alembic_version`` row, written after the tables and the version row), is committed.

    Opening a storage whose schema is complete only reads it, so workers may do it at once.
    """
    import sqlalchemy
    from sqlalchemy.pool import NullPool
    engine = sqlalchemy.create_engine(url, poolclass=NullPool)
    try:
        with engine.connect() as conn:
            return bool(conn.execute(sqlalchemy.text("SELECT count(*) FROM alembic_version")).scalar())
    except sqlalchemy.exc.SQLAlchemyError:       # no such table (a new database), or not reachable yet
        return False
    finally:
        engine.dispose()


def _open_storage(url: str, heartbeat_interval: int, grace_period: int,
                  max_retry: int | None) -> tuple[optuna.storages.BaseStorage, StaleTrialCallback]:
    """:func:`make_storage`; a database without the complete schema is opened under :data:`OPEN_LOCK`.

    Double-checked: a worker that waited for the lock finds the schema made by the one before and
    opens the storage after releasing the lock, so the workers of a new study wait for one creation,
    not for each other's openings.
    """
    if not schema_ready(url):
        with database_lock(url, OPEN_LOCK):
            if not schema_ready(url):
                _log.info("creating the Optuna tables in %s", safe_url(url))
                return make_storage(url, heartbeat_interval, grace_period, max_retry)
    return make_storage(url, heartbeat_interval, grace_period, max_retry)


def create_study(url: str, study_name: str, direction: str, *,
                 sampler: Callable[[], optuna.samplers.BaseSampler],
                 pruner: Callable[[], optuna.pruners.BasePruner], heartbeat_interval: int, grace_period: int,
                 max_retry: int | None) -> tuple[optuna.Study, StaleTrialCallback]:
    """Open the storage and create or load the study, safe when any number of workers start at once.

    The first connection to a new database creates its tables (and stamps the schema version), and
    concurrent first connections collide (on PostgreSQL the loser gets ``DuplicateTable`` or
    ``UniqueViolation``). So a worker that finds the schema incomplete (:func:`schema_ready`) opens
    the storage under :func:`~copacc.tracking.dblock.database_lock` — a PostgreSQL advisory lock that
    workers on every machine share; a file lock beside an SQLite database — and one worker creates
    the tables while the others wait. On a complete schema, opening only reads, and creating the
    study is Optuna's own race-safe step (the study name is unique in the database: the loser of two
    creations loads the winner's study, ``load_if_exists=True``). A collision that still happens
    (:func:`is_collision`: with a program that does not take the lock) is retried, up to
    :data:`OPEN_ATTEMPTS` times.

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
    db = sqlite_path(url)
    if db is not None:
        db.parent.mkdir(parents=True, exist_ok=True)
    for attempt in range(OPEN_ATTEMPTS):
        try:
            storage, stale = _open_storage(url, heartbeat_interval, grace_period, max_retry)
            study = optuna.create_study(study_name=study_name, storage=storage, sampler=sampler(),
                                        pruner=pruner(), direction=direction, load_if_exists=True)
            return study, stale
        except Exception as err:
            if attempt == OPEN_ATTEMPTS - 1 or not is_collision(err):
                raise
            _log.warning("opening the study storage %s collided with another process (%s: %s); retrying",
                         safe_url(url), type(err).__name__, (str(err).splitlines() or [''])[0][:200])
            time.sleep(0.2 * (attempt + 1) * (1 + random.random()))    # jittered: the retries spread out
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
