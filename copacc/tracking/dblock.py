"""A lock that every process reaching one database shares, on any machine: :func:`database_lock`.

Shared stores are opened by many processes at once — the workers of a search on one Optuna study, the
jobs of a sweep on one MLflow database — and their first connections race: the first one creates the
tables, and two creators collide (PostgreSQL reports the loser as ``DuplicateTable`` or
``UniqueViolation``; SQLite as "table already exists" or "database is locked"). Reading, deciding and
writing a shared record (the search's MLflow parent run) races the same way. The lock is taken where
the data are:

==============  =========================================================================================
PostgreSQL      a session-level advisory lock (``pg_advisory_lock``) on a connection of its own, held for
                the block: every client of the database, on any machine, waits for it. The server drops
                it when the connection ends, so a killed holder never leaves it held.
SQLite          an exclusive file lock (``flock``) beside the database file, ``<file>.<name>.lock``:
                SQLite is one machine's database (its locking does not hold over network file systems).
other dialects  a file lock of this machine (in the system's temporary folder), and a warning: only the
                processes of one machine are serialised.
==============  =========================================================================================

The lock makes the block exclusive for the processes that take it; the callers still retry a
collision with a process that does not (another program creating the same tables).

Examples
--------
>>> lock_key("copacc.optuna.open") == lock_key("copacc.optuna.open")
True
>>> -2**63 <= lock_key("copacc.optuna.open") < 2**63
True
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

from copacc.locks import file_lock

__all__ = ["DEFAULT_TIMEOUT_S", "DatabaseLockTimeout", "database_lock", "lock_key", "sqlite_path"]

_log = logging.getLogger("copacc.tracking")

#: seconds a process waits for :func:`database_lock` before it gives up (PostgreSQL).
DEFAULT_TIMEOUT_S = 600.0
_warned: set[str] = set()


class DatabaseLockTimeout(TimeoutError):
    """Another process held the database lock longer than the timeout."""


def lock_key(name: str) -> int:
    """The 64-bit signed advisory-lock key of ``name`` (the same on every machine and Python)."""
    return int.from_bytes(hashlib.blake2b(name.encode(), digest_size=8).digest(), "big", signed=True)


def sqlite_path(url: str) -> Path | None:
    """The file of a ``sqlite:///`` URL (None for an in-memory database or another dialect)."""
    if not url.startswith("sqlite:///"):
        return None
    path = url[len("sqlite:///"):].split("?", 1)[0]
    return None if not path or ":memory:" in path else Path(path).expanduser()


def _dialect(url: str) -> str:
    """``postgresql``, ``sqlite``, ``mysql``, ... (the part of the scheme before ``+driver``)."""
    return url.split("://", 1)[0].split("+", 1)[0].lower()


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name)


@contextlib.contextmanager
def _postgres_lock(url: str, name: str, timeout: float) -> Iterator[None]:
    """``pg_advisory_lock(lock_key(name))`` on a connection of its own, for the block."""
    import sqlalchemy
    from sqlalchemy.pool import NullPool

    key = lock_key(name)
    engine = sqlalchemy.create_engine(url, poolclass=NullPool, isolation_level="AUTOCOMMIT")
    try:
        with engine.connect() as conn:
            conn.execute(sqlalchemy.text("SELECT set_config('lock_timeout', :ms, false)"),
                         {"ms": f"{int(timeout * 1000)}ms"})
            try:
                conn.execute(sqlalchemy.text("SELECT pg_advisory_lock(:k)"), {"k": key})
            except sqlalchemy.exc.OperationalError as err:
                if "lock timeout" not in str(err).lower():
                    raise
                from copacc.tracking.secrets import mask_credentials
                raise DatabaseLockTimeout(
                    f"{mask_credentials(url)}: the lock {name!r} was held by another process for more than {timeout:.0f} s "
                    "(a worker stuck while opening the store?); expected it within seconds") from err
            try:
                yield
            finally:
                with contextlib.suppress(sqlalchemy.exc.SQLAlchemyError):
                    conn.execute(sqlalchemy.text("SELECT pg_advisory_unlock(:k)"), {"k": key})
    finally:
        engine.dispose()


def database_lock(url: str, name: str, timeout: float = DEFAULT_TIMEOUT_S) -> contextlib.AbstractContextManager:
    """An exclusive lock named ``name`` shared by every process that reaches the database at ``url``.

    Parameters
    ----------
    url : str
        An SQLAlchemy URL (``postgresql://...``, ``sqlite:///...``); the database must exist (PostgreSQL).
    name : str
        What the lock guards, e.g. ``"copacc.optuna.open"``: locks of other names do not exclude it.
    timeout : float
        Seconds to wait for a PostgreSQL lock.

    Returns
    -------
    context manager
        Holds the lock for its block.

    Raises
    ------
    DatabaseLockTimeout
        (on entry) When another process held the PostgreSQL lock longer than ``timeout``.
    """
    dialect = _dialect(url)
    if dialect == "postgresql":
        return _postgres_lock(url, name, timeout)
    if dialect == "sqlite":
        db = sqlite_path(url)
        if db is None:                       # in-memory: one process
            return contextlib.nullcontext()
        return file_lock(db.with_name(f"{db.name}.{_slug(name)}.lock"))
    if dialect not in _warned:
        _warned.add(dialect)
        _log.warning("%s databases get no lock shared across machines: only the processes of this machine are "
                     "serialised when they open the store at once (PostgreSQL and SQLite are)", dialect)
    digest = hashlib.blake2b(f"{url}\n{name}".encode(), digest_size=8).hexdigest()
    return file_lock(Path(tempfile.gettempdir()) / f"copacc-db-{digest}.lock")
