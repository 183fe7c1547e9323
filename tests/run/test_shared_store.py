"""copacc against a *shared* store: a real PostgreSQL 15 cluster and a real ``mlflow server`` on it.

Both are started by this module on loopback (:mod:`tests.pgserver`) and always stopped. The tests:

* two writer processes log runs through :mod:`copacc.tracking` to the server at once (creating the
  same experiment at the same instant): every run, param, metric step, tag and artifact arrives,
  and it is in PostgreSQL, not in a local store;
* ``python -m copacc.cli.train`` with the root key ``tracking_uri`` (no ``MLFLOW_TRACKING_URI``) logs
  its run and its model to the server; the model loads back from the server and reproduces the
  logged metric;
* two ``python -m copacc.cli.search`` workers share one Optuna study in PostgreSQL: unique trial
  numbers 0..M-1, ``n_trials`` finished trials in the study (a study total), both workers ran
  trials, one MLflow child run per trial on the server.

The twin data set of the app tests is built in the background while the servers start. A last
test opens a study with the bare ``postgresql://`` URL the docs show (SQLAlchemy 2.1 reads it as
psycopg 3, a dependency of copacc for that reason).
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import pytest

from tests.pgserver import MlflowServer, PostgresCluster, postgres_cluster, require_postgres

#: slow; one xdist worker for the whole module under ``--dist loadgroup`` (else each worker that gets one of
#: its tests starts its own cluster, server and data build)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("shared-store")]

ROOT = Path(__file__).resolve().parents[2]

#: the small twin of tests/helpers.py (DATA): 10 + 60 + 50 events, Parquet logs, one process
DATA = ["twin.trips.trip1.n_events=10", "twin.trips.trip2.n_events=60", "twin.trips.trip3.n_events=50",
        "twin.logger.formats=[parquet]", "n_jobs=1", "progress=false"]

#: the environment variables that would point a child process at another store
_STORE_VARS = ("MLFLOW_TRACKING_URI", "COPACC_POINTED_URI", "MLFLOW_REGISTRY_URI", "MLFLOW_EXPERIMENT_NAME",
               "MLFLOW_EXPERIMENT_ID", "MLFLOW_RUN_ID")


def _env(mlruns: Path, **extra: str) -> dict[str, str]:
    """This process's environment without any tracking store, with a local store folder ``mlruns``."""
    env = {k: v for k, v in os.environ.items() if k not in _STORE_VARS}
    return {**env, "COPACC_MLRUNS": str(mlruns), "COLUMNS": "160", "PYTHONUNBUFFERED": "1", **extra}


@contextlib.contextmanager
def _processes(cmds: Sequence[Sequence[str]], envs: Sequence[dict[str, str]], logs: Sequence[Path]
               ) -> Iterator[list[subprocess.Popen]]:
    """Start ``cmds`` at once (output to ``logs``); kill whatever still runs when the block ends."""
    procs: list[subprocess.Popen] = []
    try:
        for cmd, env, log in zip(cmds, envs, logs, strict=True):
            with open(log, "wb") as out:
                procs.append(subprocess.Popen(list(cmd), cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT,
                                              stdin=subprocess.DEVNULL))
        yield procs
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=60)


def _wait_all(procs: Sequence[subprocess.Popen], logs: Sequence[Path], timeout: float) -> None:
    """Wait for every process; fail with the logs of those that failed or did not finish in time."""
    deadline = time.monotonic() + timeout
    for p in procs:
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.wait(timeout=max(1.0, deadline - time.monotonic()))
    bad = [(p, log) for p, log in zip(procs, logs, strict=True) if p.returncode != 0]
    if bad:
        msg = "\n\n".join(f"{' '.join(map(str, p.args))[:300]} -> {p.returncode} (None: still running after "
                          f"{timeout:.0f} s)\n{log.read_text(errors='replace')[-4000:]}" for p, log in bad)
        pytest.fail(msg, pytrace=False)


# --------------------------------------------------------------------------------------------
# module fixtures: the data (built in the background), the cluster, the server
# --------------------------------------------------------------------------------------------
class _Background:
    """A process that runs while the fixtures and first tests run; :meth:`result` waits for it."""

    def __init__(self, cmd: list[str], env: dict[str, str], log: Path) -> None:
        self.log = log
        self._stack = contextlib.ExitStack()
        self.proc = self._stack.enter_context(_processes([cmd], [env], [log]))[0]

    def result(self, timeout: float = 600) -> None:
        _wait_all([self.proc], [self.log], timeout)

    def close(self) -> None:
        self._stack.close()


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("shared-store")


@pytest.fixture(scope="module", autouse=True)
def twin_data(workdir: Path) -> Iterator[_Background]:
    """The EventSet of the small twin in ``<workdir>/cache``, built by the EventSet app in the background
    (the simulation takes most of a minute): the app tests wait for it, the others do not."""
    require_postgres()          # without PostgreSQL every test here skips: build nothing
    bg = _Background([sys.executable, "-m", "copacc.cli.eventset", f"cache_dir={workdir / 'cache'}",
                      f"hydra.run.dir={workdir / 'eventset'}", *DATA], _env(workdir / "mlruns-eventset"),
                     workdir / "eventset.log")
    try:
        yield bg
    finally:
        bg.close()


@pytest.fixture(scope="module")
def pg() -> Iterator[PostgresCluster]:
    """One PostgreSQL cluster for the module (a database per use)."""
    with postgres_cluster() as cluster:
        yield cluster


@pytest.fixture(scope="module")
def server_process(pg: PostgresCluster, workdir: Path) -> Iterator[MlflowServer]:
    """An ``mlflow server`` whose backend is the database ``mlflow`` of :func:`pg`, started but perhaps
    not answering yet (:meth:`MlflowServer.wait_ready`); stopped after the module."""
    srv = MlflowServer(pg.create_database("mlflow"), workdir / "server-artifacts", workdir / "mlflow-server.log")
    try:
        srv.start(timeout=None)
        yield srv
    finally:
        srv.stop()


@pytest.fixture(scope="module")
def server(server_process: MlflowServer) -> MlflowServer:
    """The server of :func:`server_process`, answering."""
    server_process.wait_ready()
    return server_process


@pytest.fixture
def server_client(server_process: MlflowServer, monkeypatch: pytest.MonkeyPatch):
    """A client of the server; copacc in this process points at it (restored afterwards)."""
    import mlflow
    from mlflow import MlflowClient
    for k in _STORE_VARS:
        monkeypatch.delenv(k, raising=False)       # point_mlflow writes them: restored at teardown
    monkeypatch.setenv("MLFLOW_TRACKING_URI", server_process.url)
    yield MlflowClient(server_process.url)
    while mlflow.active_run() is not None:
        mlflow.end_run()
    mlflow.set_tracking_uri(None)


# --------------------------------------------------------------------------------------------
# (a) two concurrent writers through copacc.tracking
# --------------------------------------------------------------------------------------------
WRITERS = ("alpha", "beta")
N_RUNS = 15
N_STEPS = 5
EXPERIMENT = "shared-writers"


def expected_run(worker: str, i: int) -> dict[str, Any]:
    """What writer ``worker`` logs in its run ``i`` (deterministic), and what the store must hold.

    Keys: ``name``; ``config`` (what is logged) and ``params`` (the flattened strings, written out by
    hand); ``start_tags`` and ``tags`` (set later); ``scalars`` (step 0); ``history`` (key -> values of
    steps 1..N_STEPS; ``loss`` logged step by step, ``val_loss`` as one history); ``artifact`` (path, text).
    """
    k = WRITERS.index(worker)
    alpha = 0.05 * (i + 1)
    layers = [8 + i, 4]
    return {
        "name": f"{worker}-{i:02d}",
        "config": {"worker": worker, "index": i, "model": {"alpha": alpha, "layers": layers},
                   "data": {"seed": 7 * i + k, "subset": None}},
        "params": {"worker": worker, "index": str(i), "model.alpha": repr(alpha), "model.layers": f"[{8 + i}, 4]",
                   "data.seed": str(7 * i + k), "data.subset": "None"},
        "start_tags": {"worker": worker, "index": str(i)},
        "tags": {"parity": "even" if i % 2 == 0 else "odd", "phase": f"done-{worker}-{i}"},
        "scalars": {"test/all/mse": 1.0 / (i + 3) + k, "test/override/mae": (i + 1) / 7.0, "n_events": float(10 + i)},
        "history": {"loss": [1.0 / (s + i + 1) + k for s in range(1, N_STEPS + 1)],
                    "val_loss": [(s + 0.5) / (i + 2) for s in range(1, N_STEPS + 1)]},
        "artifact": ("notes/run.txt", f"writer {worker}, run {i}\n" + "x" * (100 + i)),
    }


def write_runs(worker: str, n_runs: str, experiment: str, barrier: str) -> None:
    """The writer process (``python -c``): wait at the barrier, then log ``n_runs`` runs with copacc.tracking.

    Prints one JSON line: the experiment id :func:`copacc.tracking.setup` returned and the pid.
    """
    from copacc import tracking

    bdir = Path(barrier)
    (bdir / f"{worker}.ready").touch()
    deadline = time.monotonic() + 300
    while not (bdir / "go").exists():       # both create the experiment at the same instant
        if time.monotonic() > deadline:
            raise TimeoutError("no go from the test")
        time.sleep(0.02)
    exp_id = tracking.setup(experiment)
    for i in range(int(n_runs)):
        e = expected_run(worker, i)
        with tracking.start_run(experiment, run_name=e["name"], tags=e["start_tags"]):
            tracking.log_params(e["config"])
            tracking.log_metrics(e["scalars"])
            for step, v in enumerate(e["history"]["loss"], start=1):
                tracking.log_metrics({"loss": v}, step=step)
            tracking.log_history("val_loss", e["history"]["val_loss"])
            tracking.set_tags(e["tags"])
            path, text = e["artifact"]
            tracking.log_text(text, path)
    print(json.dumps({"experiment_id": exp_id, "pid": os.getpid()}))


def test_two_concurrent_writers_lose_nothing(server_process: MlflowServer, server_client, pg: PostgresCluster,
                                            workdir: Path) -> None:
    server = server_process         # the writers import copacc while the server starts; "go" once it answers
    tmp = workdir / "writers"
    barrier = tmp / "barrier"
    barrier.mkdir(parents=True)
    code = "import sys; from tests.run.test_shared_store import write_runs; write_runs(*sys.argv[1:])"
    cmds = [[sys.executable, "-c", code, w, str(N_RUNS), EXPERIMENT, str(barrier)] for w in WRITERS]
    envs = [_env(tmp / "mlruns", MLFLOW_TRACKING_URI=server.url) for _ in WRITERS]
    logs = [tmp / f"{w}.log" for w in WRITERS]
    with _processes(cmds, envs, logs) as procs:
        deadline = time.monotonic() + 300
        while not all((barrier / f"{w}.ready").exists() for w in WRITERS):
            assert time.monotonic() < deadline and all(p.poll() is None for p in procs), \
                "\n".join(log.read_text()[-3000:] for log in logs)
            time.sleep(0.05)
        server.wait_ready()
        (barrier / "go").touch()
        _wait_all(procs, logs, timeout=300)
    out = {w: json.loads(log.read_text().strip().splitlines()[-1]) for w, log in zip(WRITERS, logs, strict=True)}

    client = server_client
    # one experiment, the one both writers got from setup()
    exps = client.search_experiments(filter_string=f"name = '{EXPERIMENT}'")
    assert len(exps) == 1
    exp_id = exps[0].experiment_id
    assert {o["experiment_id"] for o in out.values()} == {exp_id}
    assert exps[0].artifact_location.startswith("mlflow-artifacts:")        # the server's, not a local folder

    runs = client.search_runs([exp_id], max_results=1000)
    expected = {e["name"]: (w, e) for w in WRITERS for e in (expected_run(w, i) for i in range(N_RUNS))}
    assert len(runs) == 2 * N_RUNS == len(expected)
    assert len({r.info.run_id for r in runs}) == len(runs)
    assert sorted(r.info.run_name for r in runs) == sorted(expected)
    n_metric_rows = n_param_rows = 0
    for r in runs:
        w, e = expected[r.info.run_name]
        rid = r.info.run_id
        assert r.info.status == "FINISHED", r.info.run_name
        assert r.data.params == e["params"], r.info.run_name
        latest = {**e["scalars"], **{k: v[-1] for k, v in e["history"].items()}}
        assert r.data.metrics == latest, r.info.run_name
        tags = r.data.tags
        assert {k: tags.get(k) for k in (*e["start_tags"], *e["tags"])} == {**e["start_tags"], **e["tags"]}
        assert tags["mlflow.runName"] == e["name"]
        assert tags["copacc.process"].split(":")[2] == str(out[w]["pid"])   # written by that writer's process
        for key, values in e["history"].items():
            hist = sorted((m.step, m.value) for m in client.get_metric_history(rid, key))
            assert hist == list(enumerate(values, start=1)), (r.info.run_name, key)
        path, text = e["artifact"]
        assert [a.path for a in client.list_artifacts(rid, "notes")] == [path]
        local = client.download_artifacts(rid, path, str(tmp / "dl" / rid))
        assert Path(local).read_text() == text, r.info.run_name
        n_metric_rows += len(e["scalars"]) + sum(len(v) for v in e["history"].values())
        n_param_rows += len(e["params"])

    # the rows are in PostgreSQL (the server's backend), exactly as many as were written
    ids = [r.info.run_id for r in runs]

    def count(sql: str) -> int:
        return pg.query("mlflow", sql, (ids,))[0][0]

    assert pg.query("mlflow", "SELECT count(*) FROM experiments WHERE name = %s", (EXPERIMENT,)) == [(1,)]
    assert pg.query("mlflow", "SELECT count(*) FROM runs WHERE experiment_id = %s", (int(exp_id),)) == [(2 * N_RUNS,)]
    assert count("SELECT count(*) FROM runs WHERE run_uuid = ANY(%s) AND status = 'FINISHED'") == 2 * N_RUNS
    assert count("SELECT count(*) FROM metrics WHERE run_uuid = ANY(%s)") == n_metric_rows
    assert count("SELECT count(*) FROM params WHERE run_uuid = ANY(%s)") == n_param_rows
    # the artifacts are in the server's artifacts folder, and nothing went to a local store
    stored = sorted((workdir / "server-artifacts").rglob("notes/run.txt"))
    assert len(stored) == 2 * N_RUNS
    assert not (tmp / "mlruns" / "mlflow.db").exists()
    assert not list((tmp / "mlruns").rglob("run.txt"))


# --------------------------------------------------------------------------------------------
# (b) the training app logs to the server named by the root config key tracking_uri
# --------------------------------------------------------------------------------------------
def test_train_app_logs_run_and_model_to_the_server(server, server_client, twin_data: _Background,
                                                    workdir: Path) -> None:
    import numpy as np
    import pandas as pd

    from copacc import tracking
    tmp = workdir / "train"
    tmp.mkdir()
    twin_data.result()
    log = tmp / "train.log"
    cmd = [sys.executable, "-m", "copacc.cli.train", "experiment=baseline/mean", "experiment_name=shared-train",
           f"tracking_uri={server.url}", f"cache_dir={workdir / 'cache'}", f"hydra.run.dir={tmp / 'run'}", *DATA]
    env = _env(tmp / "mlruns")
    assert "MLFLOW_TRACKING_URI" not in env
    with _processes([cmd], [env], [log]) as procs:
        _wait_all(procs, [log], timeout=600)
    text = log.read_text()
    assert "reused cached EventSet" in (tmp / "run" / "train.log").read_text()   # the background build's

    client = server_client
    exp = client.get_experiment_by_name("shared-train")
    assert exp is not None, text[-3000:]
    runs = client.search_runs([exp.experiment_id])
    assert len(runs) == 1
    run = runs[0]
    rid, m = run.info.run_id, run.data.metrics
    assert run.info.status == "FINISHED" and rid in text
    assert run.data.tags["family"] == "MeanProfile" and run.data.params["seed"] == "0"
    for key in ("test/all/mse", "test/override/mse", "test/all/n_events", "check/model_reload_identical"):
        assert key in m, key
    assert m["check/model_reload_identical"] == 1.0 and m["test/all/n_events"] > 0
    assert {"tables/predictions.csv", "tables/folds.csv"} <= {a.path for a in client.list_artifacts(rid, "tables")}
    # the logged model: on the server, linked to the run, ready; it loads through the server (after the
    # tamper check against the hashes in PostgreSQL) and reproduces the logged test MSE
    models = client.search_logged_models(experiment_ids=[exp.experiment_id])
    assert [(x.name, x.source_run_id, str(x.status)) for x in models] == [("model", rid, "READY")]
    assert models[0].artifact_location.startswith("mlflow-artifacts:")
    from copacc.data.eventset import EventSet
    pred = pd.read_csv(client.download_artifacts(rid, "tables/predictions.csv", str(tmp / "dl")))
    es = EventSet.load(Path(run.data.tags["eventset"]))
    idx = pd.MultiIndex.from_arrays([es.trip, es.event]).get_indexer(pd.MultiIndex.from_frame(pred[["trip", "event"]]))
    model = tracking.load_predictor(f"models:/{models[0].model_id}")
    mse = ((np.asarray(model.predict(es.contexts[idx]), float) - es.profiles[idx]) ** 2).mean(axis=1)
    assert mse.mean() == pytest.approx(m["test/all/mse"], rel=1e-9)
    # nothing in the local store
    assert not (tmp / "mlruns" / "mlflow.db").exists()
    assert not (tmp / "mlruns" / "artifacts").exists() or not any((tmp / "mlruns" / "artifacts").iterdir())


# --------------------------------------------------------------------------------------------
# (c) two search workers share one Optuna study in PostgreSQL
# --------------------------------------------------------------------------------------------
STUDY = "shared_ridge"
N_TRIALS = 4
METRIC = "test/override/mse"
#: a fast search space: the ridge baseline (no clusters, two figures per trial) over its penalty
SHARED_RIDGE = f"""\
# @package _global_
hparams_search:
  study_name: {STUDY}
  metric: {METRIC}
  direction: minimize
  n_trials: {N_TRIALS}
  storage: null
  best_out: null
  heartbeat_interval: 1
  grace_period: 60
  max_retry: 0
  poll_interval: 1
  sampler: {{_target_: optuna.samplers.TPESampler, seed: '${{seed}}', n_startup_trials: 10}}
  pruner: {{_target_: optuna.pruners.NopPruner}}
  params:
    model.alpha: {{type: float, low: 1.0e-3, high: 1.0e+3, log: true}}
"""

#: a search worker: import what a trial needs, wait at the barrier, then run ``python -m copacc.cli.search``
#: (so that the two workers race from the first trial, not from whenever each finished importing)
_SEARCH_WORKER = """\
import runpy, sys, time
from pathlib import Path
import copacc.run.train, copacc.search, copacc.tracking, copacc.zoo.end_to_end, optuna   # noqa: F401
barrier, name = Path(sys.argv[1]), sys.argv[2]
(barrier / f"{name}.ready").touch()
deadline = time.monotonic() + 300
while not (barrier / "go").exists():
    if time.monotonic() > deadline:
        raise SystemExit("no go from the test")
    time.sleep(0.02)
sys.argv = ["copacc.cli.search", *sys.argv[3:]]
runpy.run_module("copacc.cli.search", run_name="__main__", alter_sys=True)
"""


def test_two_search_workers_share_one_postgresql_study(pg: PostgresCluster, server, server_client,
                                                      twin_data: _Background, workdir: Path) -> None:
    import optuna
    tmp = workdir / "search"
    (tmp / "conf" / "hparams_search").mkdir(parents=True)
    (tmp / "conf" / "hparams_search" / f"{STUDY}.yaml").write_text(SHARED_RIDGE)
    barrier = tmp / "barrier"
    barrier.mkdir()
    storage = pg.create_database("optuna")
    workers = ("w0", "w1")

    def cmd(w: str) -> list[str]:
        return [sys.executable, "-c", _SEARCH_WORKER, str(barrier), w, f"hparams_search={STUDY}",
                f"hydra.searchpath=[file://{tmp / 'conf'}]", f"hydra.run.dir={tmp / w}",
                f"hparams_search.storage={storage}", f"hparams_search.best_out={tmp / w / 'best.yaml'}",
                f"tracking_uri={server.url}", f"cache_dir={workdir / 'cache'}", "experiment_name=shared-search",
                "model=ridge", *DATA]

    twin_data.result()
    # one machine, two processes: one local store folder, whose file lock serialises the creation of the
    # study's MLflow parent run. Workers on two machines (a folder each) create two parent runs: that lock
    # is local (copacc.search.records.StudyRecord.open_parent)
    envs = [_env(tmp / "mlruns") for _ in workers]
    logs = [tmp / f"{w}.log" for w in workers]
    with _processes([cmd(w) for w in workers], envs, logs) as procs:
        deadline = time.monotonic() + 300
        while not all((barrier / f"{w}.ready").exists() for w in workers):
            assert time.monotonic() < deadline and all(p.poll() is None for p in procs), \
                "\n".join(log.read_text()[-3000:] for log in logs)
            time.sleep(0.05)
        (barrier / "go").touch()
        _wait_all(procs, logs, timeout=600)
        pids = {p.pid for p in procs}

    # the study, read from PostgreSQL directly: unique trial numbers 0..M-1
    numbers = [n for (n,) in pg.query("optuna", "SELECT t.number FROM trials t JOIN studies s USING (study_id) "
                                      "WHERE s.study_name = %s ORDER BY t.trial_id", (STUDY,))]
    assert sorted(numbers) == list(range(len(numbers))), numbers
    study = optuna.load_study(study_name=STUDY, storage=storage)
    S = optuna.trial.TrialState
    states = [t.state for t in study.trials]
    assert [t.number for t in study.trials] == sorted(numbers)
    # n_trials is the study's total of finished trials, not a number per worker: two workers racing for
    # the last trial may both start it (at most workers - 1 extra, copacc.search.runner)
    finished = sum(s in (S.COMPLETE, S.PRUNED) for s in states)
    assert N_TRIALS <= finished <= N_TRIALS + len(workers) - 1, states
    assert set(states) == {S.COMPLETE}, states

    # one MLflow child run per trial, on the server; both worker processes ran trials
    client = server_client
    exp = client.get_experiment_by_name("shared-search")
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    children = [r for r in runs if r.data.tags.get("optuna_study") == STUDY and "mlflow.parentRunId" in r.data.tags]
    parents = [r for r in runs if r.data.tags.get("search") == "optuna"]
    by_trial = {int(r.data.tags["optuna_trial"]): r for r in children}
    assert len(children) == len(by_trial) == len(study.trials)
    assert sorted(by_trial) == [t.number for t in study.trials]
    assert len(parents) == 1 and parents[0].info.status == "FINISHED"
    assert study.user_attrs["mlflow_parent_runs"] == {server.url: parents[0].info.run_id}
    for t in study.trials:
        r = by_trial[t.number]
        assert t.user_attrs["mlflow_run_id"] == r.info.run_id
        assert r.info.status == "FINISHED" and r.data.tags["optuna_state"] == t.state.name
        assert r.data.tags["mlflow.parentRunId"] == parents[0].info.run_id
        assert r.data.metrics[METRIC] == t.value
    ran = {int(r.data.tags["copacc.process"].split(":")[2]) for r in children}
    assert ran == pids, (ran, pids)
    assert not (tmp / "mlruns" / "mlflow.db").exists() and not (tmp / "mlruns" / "optuna.db").exists()


# --------------------------------------------------------------------------------------------
# the URL form the docs show
# --------------------------------------------------------------------------------------------
def test_the_documented_bare_postgresql_url_opens_a_study(pg: PostgresCluster) -> None:
    from copacc.search.storage import create_study
    pg.create_database("bare_url")
    url = pg.url("bare_url", driver=None)
    assert url.startswith("postgresql://")
    study, _ = create_study(url, "bare", "minimize", sampler=lambda: None, pruner=lambda: None,
                            heartbeat_interval=30, grace_period=120, max_retry=0)
    study.optimize(lambda t: t.suggest_float("x", 0, 1), n_trials=2)
    assert [t.number for t in study.trials] == [0, 1]
