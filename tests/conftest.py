"""Shared fixtures: the small twin of the fast tests and the default twin of the slow ones, each simulated
once per test session and shared by every xdist worker through the data cache's file lock; small configs."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from copacc.data.twin.config import LoggerConfig, TripConfig, TwinConfig
from copacc.data.twin.dataset import TwinDataset, cached_dataset

ROOT = Path(__file__).resolve().parents[1]


def small_config(n: int = 3, formats: tuple[str, ...] = ("parquet", "mdf4"), **kw) -> TwinConfig:
    """Three trips (one per type) of ``n`` events each."""
    trips = {"trip1": TripConfig("forced_acc", n), "trip2": TripConfig("manual", n), "trip3": TripConfig("shared", n)}
    return TwinConfig(trips=trips, logger=LoggerConfig(formats=list(formats)), **kw)


#: the small twin of the fast tests: 14 forced-ACC, 36 manual and 30 shared-control events (seed 0), both log
#: formats and the noise-free state. Big enough for every protocol and fit of the fast tier (K selection,
#: the classifier's 5-fold CV in the training part); the calibrated figures (event counts, K = 3, the
#: ARI, the regression to the mean) are the default twin's, checked by the slow tier.
SMALL_TRIPS = {"trip1": ("forced_acc", 14), "trip2": ("manual", 36), "trip3": ("shared", 30)}


def small_twin_config() -> TwinConfig:
    """The configuration of :func:`small_ds` (the default twin with fewer events per trip)."""
    return TwinConfig(trips={k: TripConfig(t, n) for k, (t, n) in SMALL_TRIPS.items()})


def shared_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cache folder every xdist worker of this test session shares (the parent of the workers' own
    temporary folders), or ``$COPACC_TEST_CACHE``: the data sets of the session fixtures are made once,
    by the first worker that asks, under the cache's file lock, and read by the others."""
    env = os.environ.get("COPACC_TEST_CACHE")
    if env:
        root = Path(env)
    else:
        base = tmp_path_factory.getbasetemp()
        root = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "copacc-shared-cache"
    root.mkdir(parents=True, exist_ok=True)
    return root


def cached_eventset(ds: TwinDataset, cache: Path):
    """The EventSet of a twin data set's logs and its build report, built once per (data set, build code)
    under a file lock and read by every other worker. ``COPACC_TEST_FRESH_BUILD=1`` builds every time
    (the mutation runner changes the builder in memory, where the build key cannot see it)."""
    import pickle

    from copacc.data.build import BuildConfig, build_eventset
    from copacc.data.eventset import EventSet
    from copacc.locks import file_lock
    from copacc.run.data import build_key
    r = ds.root
    args = (r / "logs", r / "annotations.csv")
    if os.environ.get("COPACC_TEST_FRESH_BUILD"):
        return build_eventset(*args, trips=r / "trips.csv", progress=False)
    key = f"eventset-{ds.manifest['config_key']}-{build_key(BuildConfig())}"
    target = cache / key
    with file_lock(cache / f".{key}.lock"):
        if not (target / "report.pkl").is_file():
            es, report = build_eventset(*args, trips=r / "trips.csv", progress=False)
            es.save(target)
            (target / "report.pkl").write_bytes(pickle.dumps(report))
    return EventSet.load(target), pickle.loads((target / "report.pkl").read_bytes())


@pytest.fixture(scope="session")
def test_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The session's shared cache folder (:func:`shared_cache`)."""
    return shared_cache(tmp_path_factory)


@pytest.fixture(scope="session")
def small_ds(test_cache: Path) -> TwinDataset:
    """The small twin (:data:`SMALL_TRIPS`, seed 0), simulated once per test session for all workers."""
    return cached_dataset(small_twin_config(), 0, test_cache, progress=False)[0]


@pytest.fixture(scope="session")
def small_es(small_ds: TwinDataset, test_cache: Path):
    """The EventSet built from the small twin's logs (noisy, multi-rate) and its build report."""
    return cached_eventset(small_ds, test_cache)


@pytest.fixture(scope="session")
def default_ds(test_cache: Path) -> TwinDataset:
    """The default data set (223 events, seed 0), simulated once per test session for all workers (slow
    tests only: the fast tier uses :func:`small_ds`)."""
    return cached_dataset(TwinConfig(), 0, test_cache, progress=False)[0]


@pytest.fixture(scope="session")
def default_es(default_ds: TwinDataset, test_cache: Path):
    """The EventSet built from the default data set's logs and its build report (slow tests only)."""
    return cached_eventset(default_ds, test_cache)


@pytest.fixture(scope="session", autouse=True)
def _one_openmp_thread():
    """One OpenMP thread in the test process (as the train app does): on 2 busy cores, OpenMP fits of
    tiny data (hist gradient boosting) are otherwise many times slower. Results do not depend on it."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1, user_api="openmp"):
        yield


#: set in-process by copacc.tracking.point_mlflow (and MLflow's set_tracking_uri), not by monkeypatch
_TRACKING_ENV = ("MLFLOW_TRACKING_URI", "COPACC_POINTED_URI")


@pytest.fixture(autouse=True)
def _tracking_env_restored():
    """Every test leaves the tracking variables of the environment as it found them. Apps run
    in-process point MLflow at their store by writing them; left behind, a later test's subprocess
    (a fresh install's app, say) would take the stale URI for one its user had set."""
    before = {k: os.environ.get(k) for k in _TRACKING_ENV}
    yield
    for k, v in before.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


# --- tracking stores (tests of copacc.tracking) ---
@pytest.fixture(scope="session")
def empty_db(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An initialised, empty tracking database, made once: MLflow's schema migrations on a new
    SQLite file take 3-5 s, so the stores of most tests start from a copy of this one."""
    from mlflow import MlflowClient
    db = tmp_path_factory.mktemp("template") / "mlflow.db"
    MlflowClient(f"sqlite:///{db.as_posix()}").search_experiments()
    return db


@pytest.fixture
def fresh_store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty store folder (no database yet); MLflow's tracking URI and active runs are reset after."""
    import mlflow
    store = tmp_path / "mlruns"
    monkeypatch.setenv("COPACC_MLRUNS", str(store))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)  # restored by monkeypatch at teardown
    yield store
    while mlflow.active_run() is not None:
        mlflow.end_run()
    mlflow.set_tracking_uri(None)


@pytest.fixture
def store(fresh_store: Path, empty_db: Path) -> Path:
    """A store whose database is a copy of the initialised template."""
    import shutil
    fresh_store.mkdir()
    shutil.copy(empty_db, fresh_store / "mlflow.db")
    return fresh_store


#: fixtures of the default twin: the slow tier's (simulating it costs every fast session ~30 s of a worker)
_DEFAULT_TWIN = {"default_ds", "default_es"}


#: doctests of the slow tier: their examples compile numba kernels (tslearn, sktime: 5-20 s a process)
SLOW_DOCTESTS = {"copacc/zoo/ts_clustering.py"}


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the :data:`SLOW_DOCTESTS` slow (before ``-m`` deselects); then a fast test that asks for the
    default twin is a collection error: mark it slow or use the small twin."""
    for it in items:
        if isinstance(it, pytest.DoctestItem) and Path(it.path).relative_to(ROOT).as_posix() in SLOW_DOCTESTS:
            it.add_marker(pytest.mark.slow)
    bad = [it.nodeid for it in items if _DEFAULT_TWIN & set(getattr(it, "fixturenames", ()))
           and it.get_closest_marker("slow") is None]
    if bad:
        raise pytest.UsageError("fast tests must not use the default twin (mark them slow, or use small_ds / "
                                f"small_es): {bad[:5]}{' …' if len(bad) > 5 else ''}")
    dist = config.getoption("dist", "no") if config.pluginmanager.hasplugin("xdist") else "no"
    items[:] = builders_first(items, steal=dist == "worksteal")


#: fixtures whose first use simulates and builds a shared twin (the others then wait for it)
_TWINS = ({"small_ds", "small_es"}, _DEFAULT_TWIN)
#: tests that run the twin's compiled kernel (numba compiles it on a fresh install's first use)
_KERNEL_PATHS = ("copacc/data/twin/", "tests/data/twin/")


def builders_first(items: list[pytest.Item], steal: bool = False) -> list[pytest.Item]:
    """Order the tests so that the shared twins are made while the other worker works.

    ``--dist load`` / ``loadgroup`` hand out tests in turn, one to each worker: the first test of each
    twin, then the tests that need no twin (those that run the twin's kernel last: it is compiled by
    then), then the twins' other tests — each twin's first test goes to its own worker, the other keeps
    busy instead of waiting for the lock. ``--dist worksteal`` (``steal``) gives each worker a contiguous
    part: the first tests of the twins and their other tests, then the rest — the first worker makes the
    twin and uses it, the second starts on tests that need none. The order within each group is kept."""
    uses = [next((k for k, tw in enumerate(_TWINS) if tw & set(getattr(it, "fixturenames", ()))), None)
            for it in items]
    first = [next((i for i, u in enumerate(uses) if u == k), None) for k in range(len(_TWINS))]
    first = [i for i in first if i is not None]
    kernel = [Path(it.path).relative_to(ROOT).as_posix().startswith(_KERNEL_PATHS) for it in items]
    free = [i for i, u in enumerate(uses) if u is None and not kernel[i] and i not in first]
    late = [i for i, u in enumerate(uses) if u is None and kernel[i] and i not in first]
    rest = [i for i, u in enumerate(uses) if u is not None and i not in first]
    order = first + rest + free + late if steal else first + free + late + rest
    return [items[i] for i in order]
