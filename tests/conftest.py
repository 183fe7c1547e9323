"""Shared fixtures: the default twin data set (simulated once per session) and small configs."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from copacc.data.twin.config import LoggerConfig, TripConfig, TwinConfig
from copacc.data.twin.dataset import TwinDataset, simulate_dataset

ROOT = Path(__file__).resolve().parents[1]


def small_config(n: int = 3, formats: tuple[str, ...] = ("parquet", "mdf4"), **kw) -> TwinConfig:
    """Three trips (one per type) of ``n`` events each."""
    trips = {"trip1": TripConfig("forced_acc", n), "trip2": TripConfig("manual", n), "trip3": TripConfig("shared", n)}
    return TwinConfig(trips=trips, logger=LoggerConfig(formats=list(formats)), **kw)


@pytest.fixture(scope="session")
def default_ds(tmp_path_factory: pytest.TempPathFactory) -> TwinDataset:
    """The default data set (223 events, seed 0), simulated once for the whole session."""
    out = tmp_path_factory.mktemp("twin-default")
    return simulate_dataset(TwinConfig(), seed=0, out_dir=out, n_jobs=1, progress=False)


@pytest.fixture(scope="session")
def default_es(default_ds: TwinDataset):
    """The EventSet built from the default data set's logs (noisy, multi-rate) and its report."""
    from copacc.data.build import build_eventset
    r = default_ds.root
    return build_eventset(r / "logs", r / "annotations.csv", trips=r / "trips.csv", progress=False)


@pytest.fixture(scope="session")
def default_truth_events(default_ds: TwinDataset):
    """Events of the default data set computed from the noise-free 100 Hz state (same annotations)."""
    import pandas as pd

    from copacc.data.build import BuildConfig, events_from_frame
    from copacc.data.events import read_annotations
    from copacc.data.ingest.raw import RawLog
    from copacc.data.ingest.sync import synchronise

    root = default_ds.root
    ann = read_annotations(root / "annotations.csv")
    trips = pd.read_csv(root / "trips.csv").set_index("trip")
    rows = []
    logged = ["speed", "accel_lat", "yaw_rate", "steering_angle", "throttle", "brake", "acc_accel_request",
              "acc_state", "acc_set_speed", "target_valid", "target_distance", "target_rel_speed", "target_accel",
              "turn_signal", "lane_id", "lane_offset", "speed_limit"]
    for trip in trips.index:
        st = pd.read_parquet(root / "truth" / f"{trip}_state.parquet")
        t = st["t"].to_numpy()
        sig = {c: (t, st[c].to_numpy(float)) for c in logged}
        sig["accel_long"] = (t, st["accel_imu"].to_numpy(float))   # what the IMU measures, without noise/bias
        sf = synchronise(RawLog(f"truth {trip}", sig), 50.0)
        r, _ = events_from_frame(sf, ann[ann["trip"] == trip], trips.loc[trip, "trip_type"], "d000", BuildConfig())
        rows += r
    return rows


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
