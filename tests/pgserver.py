"""Throwaway servers for tests of shared stores: a PostgreSQL cluster and an ``mlflow server`` on it.

Both listen on loopback only, on free ports, and are always stopped when their ``with`` block ends
(also when the test in it fails). Not a test module: tests import it
(``from tests.pgserver import postgres_cluster, mlflow_server``).

PostgreSQL
----------
:func:`postgres_cluster` runs ``initdb`` (trust authentication, one superuser ``copacc``) in a new
temporary folder, starts ``postgres`` with ``pg_ctl`` on ``127.0.0.1:<free port>`` (its Unix socket
in the same folder) and yields a :class:`PostgresCluster`; :meth:`PostgresCluster.create_database`
makes a database and returns its SQLAlchemy URL (``postgresql+psycopg2://copacc@127.0.0.1:<port>/<name>``).
``initdb`` refuses to run as root: under root (CI containers) every PostgreSQL command runs as the
system user ``postgres`` (``runuser -u postgres --``), which then owns the cluster's folder.

Without the PostgreSQL binaries on ``PATH`` the test is skipped (:func:`require_postgres`), unless
``COPACC_REQUIRE_POSTGRES=1``: then it fails, so a CI job whose image lost PostgreSQL cannot pass
by skipping.

MLflow
------
:func:`mlflow_server` starts ``mlflow server`` (one worker, no job runner) with a database backend
and a local artifacts folder served through the server (``--artifacts-destination``), waits until
``/health`` answers and yields a :class:`MlflowServer`; it is stopped by terminating its process
group. A fixture that wants to do something else while the server imports MLflow uses
:class:`MlflowServer` itself: ``start(timeout=None)``, later :meth:`MlflowServer.wait_ready`, and
:meth:`MlflowServer.stop` in a ``finally``.

Examples
--------
>>> free_port() > 0
True
>>> with postgres_cluster() as pg:                                        # doctest: +SKIP
...     url = pg.create_database("mlflow")
...     with mlflow_server(url, tmp / "artifacts", tmp) as server:
...         os.environ["MLFLOW_TRACKING_URI"] = server.url
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from collections.abc import Iterator, Sequence
from pathlib import Path

import pytest

__all__ = [
    "ENV_REQUIRE", "PG_BINARIES", "PG_USER", "free_port", "require_postgres", "PostgresCluster", "postgres_cluster",
    "MlflowServer", "mlflow_server",
]

#: ``COPACC_REQUIRE_POSTGRES=1``: missing PostgreSQL binaries fail the test instead of skipping it.
ENV_REQUIRE = "COPACC_REQUIRE_POSTGRES"
#: the PostgreSQL programs the cluster needs on ``PATH``.
PG_BINARIES = ("initdb", "pg_ctl", "postgres")
#: the cluster's superuser (trust authentication on loopback: no password).
PG_USER = "copacc"
#: the system account that runs PostgreSQL when the tests run as root.
_SYSTEM_USER = "postgres"


def free_port() -> int:
    """A TCP port of 127.0.0.1 that is free now (bound to port 0, then released).

    Returns
    -------
    int
    """
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def require_postgres() -> None:
    """Skip the calling test when the PostgreSQL binaries are not on ``PATH``.

    Under ``COPACC_REQUIRE_POSTGRES=1`` the test fails instead. Running as root also needs
    ``runuser`` and the system user ``postgres``.
    """
    missing = [b for b in PG_BINARIES if shutil.which(b) is None]
    if os.geteuid() == 0:
        if shutil.which("runuser") is None:
            missing.append("runuser")
        try:
            import pwd
            pwd.getpwnam(_SYSTEM_USER)
        except KeyError:
            missing.append(f"the system user {_SYSTEM_USER!r} (initdb refuses to run as root)")
    if not missing:
        return
    why = f"PostgreSQL is not available: {', '.join(missing)} not found (PATH={os.environ.get('PATH', '')})"
    if os.environ.get(ENV_REQUIRE) == "1":
        pytest.fail(f"{why}; {ENV_REQUIRE}=1 requires it", pytrace=False)
    pytest.skip(why)


def _tail(path: Path, n: int = 4000) -> str:
    try:
        return path.read_text(errors="replace")[-n:]
    except OSError as err:
        return f"(no log: {err})"


class PostgresCluster:
    """A PostgreSQL cluster in its own temporary folder, listening on ``127.0.0.1:<port>``.

    Use :func:`postgres_cluster`, which starts and always stops it. The folder (data, socket, log)
    is made with :func:`tempfile.mkdtemp` outside pytest's temporary folders, which are private to
    the user running pytest: under root it must be reachable by the user ``postgres``.

    Parameters
    ----------
    root : Path, optional
        Parent of the cluster's folder (default: the system's temporary folder).

    Attributes
    ----------
    dir : Path
        The cluster's folder: ``data/`` (the cluster), ``postgres.log``, the Unix socket.
    port : int
        The TCP port (0 until started).
    """

    def __init__(self, root: Path | None = None) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="copacc-pg-", dir=root))
        self.data = self.dir / "data"
        self.log = self.dir / "postgres.log"
        self.port = 0
        self._as_root = os.geteuid() == 0
        self._running = False

    # -- commands ----------------------------------------------------------------------------
    def _cmd(self, *args: str) -> list[str]:
        """``args`` as run by the cluster's owner (``runuser -u postgres --`` under root)."""
        return ["runuser", "-u", _SYSTEM_USER, "--", *args] if self._as_root else list(args)

    def _run(self, args: Sequence[str], timeout: float = 120) -> subprocess.CompletedProcess:
        r = subprocess.run(self._cmd(*args), capture_output=True, text=True, timeout=timeout, cwd=self.dir,
                           env={**os.environ, "LC_ALL": "C"}, stdin=subprocess.DEVNULL)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(args)} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}\n"
                               f"server log:\n{_tail(self.log)}")
        return r

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self, attempts: int = 3) -> None:
        """``initdb`` the cluster, then start it on a free port (another port if that one was taken).

        Raises
        ------
        RuntimeError
            With the command's output and the server log, when the cluster does not start.
        """
        if self._as_root:
            import pwd
            pw = pwd.getpwnam(_SYSTEM_USER)
            os.chown(self.dir, pw.pw_uid, pw.pw_gid)
            os.chmod(self.dir, 0o700)
        self._run(["initdb", "-D", str(self.data), "-A", "trust", "-U", PG_USER, "--no-sync", "-E", "UTF8",
                   "--locale=C"])
        for attempt in range(attempts):
            self.port = free_port()
            # fsync off: a throwaway cluster; no other listeners than loopback TCP and the folder's socket
            opts = f"-h 127.0.0.1 -p {self.port} -k {self.dir} -c fsync=off -c full_page_writes=off"
            try:
                self._running = True      # from here on stop() must run, even if start fails half-way
                self._run(["pg_ctl", "-D", str(self.data), "-o", opts, "-l", str(self.log), "-w", "-t", "60",
                           "start"])
                return
            except RuntimeError:
                self.stop()
                if attempt == attempts - 1 or "Address already in use" not in _tail(self.log):
                    raise

    def stop(self) -> None:
        """Stop the cluster (fast shutdown; immediate if that hangs). Safe to call twice."""
        if not self._running:
            return
        try:
            self._run(["pg_ctl", "-D", str(self.data), "-m", "fast", "-w", "-t", "60", "stop"], timeout=90)
        except (RuntimeError, subprocess.TimeoutExpired):
            with contextlib.suppress(RuntimeError, subprocess.TimeoutExpired):
                self._run(["pg_ctl", "-D", str(self.data), "-m", "immediate", "-w", "stop"], timeout=60)
        self._running = False

    def remove(self) -> None:
        """Delete the cluster's folder (after :meth:`stop`)."""
        shutil.rmtree(self.dir, ignore_errors=True)

    # -- databases ---------------------------------------------------------------------------
    def url(self, database: str = "postgres", driver: str | None = "psycopg2") -> str:
        """The SQLAlchemy URL of ``database``: ``postgresql+psycopg2://copacc@127.0.0.1:<port>/<database>``.

        The driver is named because SQLAlchemy 2.1 reads a bare ``postgresql://`` as psycopg 3, which
        is not installed (psycopg2-binary is); ``driver=None`` gives the bare form.
        """
        scheme = f"postgresql+{driver}" if driver else "postgresql"
        return f"{scheme}://{PG_USER}@127.0.0.1:{self.port}/{database}"

    def connect(self, database: str = "postgres"):
        """A psycopg2 connection to ``database`` (autocommit); close it (or use it in ``with closing(...)``)."""
        import psycopg2
        conn = psycopg2.connect(host="127.0.0.1", port=self.port, user=PG_USER, dbname=database, connect_timeout=10)
        conn.autocommit = True
        return conn

    def create_database(self, name: str) -> str:
        """Create the database ``name`` and return its URL (:meth:`url`).

        Parameters
        ----------
        name : str
            A plain identifier (letters, digits, ``_``).
        """
        if not name.replace("_", "").isalnum():
            raise ValueError(f"database name {name!r}: letters, digits and '_' only")
        with contextlib.closing(self.connect()) as conn, conn.cursor() as cur:
            cur.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def query(self, database: str, sql: str, args: Sequence | None = None) -> list[tuple]:
        """The rows of ``sql`` run on ``database``."""
        with contextlib.closing(self.connect(database)) as conn, conn.cursor() as cur:
            cur.execute(sql, args)
            return list(cur.fetchall())


@contextlib.contextmanager
def postgres_cluster(root: Path | None = None) -> Iterator[PostgresCluster]:
    """Start a throwaway PostgreSQL cluster on loopback; stop it and delete its folder at the end.

    Skips (or fails, :func:`require_postgres`) without the PostgreSQL binaries.

    Parameters
    ----------
    root : Path, optional
        Where the cluster's folder is made (default: the system's temporary folder).

    Yields
    ------
    PostgresCluster
        Started; :meth:`PostgresCluster.create_database` gives database URLs.
    """
    require_postgres()
    pg = PostgresCluster(root)
    try:
        pg.start()
        yield pg
    finally:
        try:
            pg.stop()
        finally:
            pg.remove()


class MlflowServer:
    """An ``mlflow server`` process (its own process group) on ``127.0.0.1:<port>``.

    Use :func:`mlflow_server`, which starts and always stops it, or call :meth:`start` and
    :meth:`stop` (in a ``finally``) yourself. The port is chosen at construction, so :attr:`url` is
    known before the server answers.

    Parameters
    ----------
    backend_store_uri : str
        The tracking database (e.g. :meth:`PostgresCluster.create_database`).
    artifacts : Path
        ``--artifacts-destination``: the folder the server keeps artifacts in (proxied uploads).
    log : Path
        The server's stdout and stderr.

    Attributes
    ----------
    port : int
    url : str
        ``http://127.0.0.1:<port>``, the tracking URI of the server's clients.
    proc : subprocess.Popen or None
    """

    def __init__(self, backend_store_uri: str, artifacts: Path, log: Path) -> None:
        self.backend_store_uri = backend_store_uri
        self.artifacts = Path(artifacts)
        self.log = Path(log)
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        self._ready = False

    def command(self) -> list[str]:
        """The server's command line (the ``mlflow`` of this interpreter)."""
        return [sys.executable, "-m", "mlflow", "server", "--backend-store-uri", self.backend_store_uri,
                "--artifacts-destination", self.artifacts.resolve().as_uri(), "--host", "127.0.0.1",
                "--port", str(self.port), "--workers", "1"]

    def start(self, timeout: float | None = 180.0) -> None:
        """Start the server; with a ``timeout``, wait until it answers (:meth:`wait_ready`).

        ``timeout=None`` returns at once: the port and URL are known, so clients can be prepared while
        the server imports MLflow (10-30 s); call :meth:`wait_ready` before using it.
        """
        self.artifacts.mkdir(parents=True, exist_ok=True)
        self.log.parent.mkdir(parents=True, exist_ok=True)
        # the server must not log to a store of the test's environment; no job runner (MLflow 3 starts
        # one plus eight huey consumer processes, each importing MLflow, for GenAI jobs tracking never uses)
        env = {k: v for k, v in os.environ.items() if not k.startswith(("MLFLOW_", "COPACC_"))}
        env.update({"PYTHONUNBUFFERED": "1", "MLFLOW_SERVER_ENABLE_JOB_EXECUTION": "false"})
        with open(self.log, "wb") as out:
            self.proc = subprocess.Popen(self.command(), stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                         env=env, cwd=self.log.parent, start_new_session=True)
        self._ready = False
        if timeout is not None:
            self.wait_ready(timeout)

    def wait_ready(self, timeout: float = 180.0) -> None:
        """Wait until ``GET /health`` answers 200 (at once if it did before).

        Raises
        ------
        RuntimeError
            With the server's log, when it exits or does not answer within ``timeout`` seconds.
        """
        if self.proc is None:
            raise RuntimeError("mlflow server not started")
        deadline = time.monotonic() + timeout
        while not self._ready:
            if self.proc.poll() is not None:
                raise RuntimeError(f"mlflow server exited ({self.proc.returncode}) before answering:\n"
                                   f"{_tail(self.log)}")
            try:
                with urllib.request.urlopen(f"{self.url}/health", timeout=5) as resp:
                    self._ready = resp.status == 200
            except (urllib.error.URLError, OSError):
                pass
            if not self._ready:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"mlflow server did not answer {self.url}/health within {timeout:.0f} s:\n"
                                       f"{_tail(self.log)}")
                time.sleep(0.5)

    def stop(self, timeout: float = 30.0) -> None:
        """Terminate the server's process group (SIGTERM, then SIGKILL) and reap it. Safe to call twice."""
        proc, self.proc = self.proc, None
        if proc is None:
            return
        for sig, wait in ((signal.SIGTERM, timeout), (signal.SIGKILL, 30.0)):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)      # the group: uvicorn's workers too
            try:
                proc.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                continue
            break
        # the leader may be gone while a worker of its group lingers
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


@contextlib.contextmanager
def mlflow_server(backend_store_uri: str, artifacts: Path, workdir: Path,
                  timeout: float = 180.0) -> Iterator[MlflowServer]:
    """Run ``mlflow server`` on loopback for the block; always stop it.

    Parameters
    ----------
    backend_store_uri : str
        The tracking database URL (PostgreSQL, or any SQLAlchemy URL MLflow accepts).
    artifacts : Path
        The folder the server stores artifacts in.
    workdir : Path
        The server's working folder; its log is ``<workdir>/mlflow-server.log``.
    timeout : float
        Seconds to wait for ``/health``.

    Yields
    ------
    MlflowServer
        Answering; its ``url`` is the tracking URI.
    """
    server = MlflowServer(backend_store_uri, artifacts, Path(workdir) / "mlflow-server.log")
    try:
        server.start(timeout=timeout)
        yield server
    finally:
        server.stop()
