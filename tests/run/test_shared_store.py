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
  trials, one MLflow child run per trial on the server, one parent run though each worker has a local
  store folder of its own (as on two machines);
* simultaneous starts (issue 27): 8 workers forked from one driver process and released at the same
  instant open a new study the way a search worker does, 10 times on new PostgreSQL databases, 10 times
  on new SQLite files, once with a new MLflow database as the tracking URI: every worker starts, every
  trial is in the study once, one parent run per search.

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

#: the small twin of tests/helpers.py (DATA): 10 + 60 + 50 events, Parquet logs, one process (conf/debug/small.yaml)
DATA = ["debug=small"]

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
    for key in ("test/all/mse", "test/override/mse", "test/all/n_events"):
        assert key in m, key
    assert run.data.tags["check.model_reload_identical"] == "true" and m["test/all/n_events"] > 0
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
    # a local store folder each, as on two machines: only the study's storage (its lock, taken by
    # copacc.search.records.StudyRecord.open_parent) keeps them to one MLflow parent run
    envs = [_env(tmp / f"mlruns-{w}") for w in workers]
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
    for w in workers:
        assert not (tmp / f"mlruns-{w}" / "mlflow.db").exists() and not (tmp / f"mlruns-{w}" / "optuna.db").exists()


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


# --------------------------------------------------------------------------------------------
# (d) N workers started at the same instant on a fresh study, again and again (issue 27)
# --------------------------------------------------------------------------------------------
#: workers started at once, and how many times (each time on a new database)
N_STARTERS = 8
N_STARTS = 10
STRESS_STUDY = "stress"
#: the stress workers' search: one trivial trial each (a number, no model)
STRESS_NODE: dict[str, Any] = {
    "study_name": STRESS_STUDY, "metric": "value", "direction": "minimize", "n_trials": N_STARTERS,
    "heartbeat_interval": 30, "grace_period": 120, "max_retry": 0,
    "params": {"model.alpha": {"type": "float", "low": 0.0, "high": 1.0}}}


def _stress_worker(i: int, start: dict[str, str]) -> None:
    """One worker of a start (a forked child): open the study and its parent run the way a search worker
    does — :func:`copacc.search.storage.create_study`, ``check_study``, ``StudyRecord.open_parent`` —
    then run one trivial trial (a number, no model, no run of its own: MLflow requests are what a start
    costs here), which records the worker's pid and the parent run it got.
    Every worker has a local store folder of its own, as on a machine of its own: nothing but the shared
    stores (the study's database, the tracking store) can serialise them."""
    import optuna

    from copacc import tracking
    from copacc.search import records, storage
    from copacc.search.config import DEFAULTS, SearchSettings
    from copacc.search.space import parse_space, sample_params

    os.chdir(start["dir"])                    # relative paths (MLflow's default artifact root) land here
    os.environ["COPACC_MLRUNS"] = str(Path(start["dir"]) / f"mlruns-{i}")
    os.environ["MLFLOW_TRACKING_URI"] = start["tracking_uri"]
    hs = {**DEFAULTS, **STRESS_NODE}
    s = SearchSettings(hs=hs, specs=parse_space(hs["params"]), space_name=STRESS_STUDY, config_name="search",
                       searchpath=[], base_overrides=[], run_dir=Path(start["dir"]) / f"run-{i}",
                       experiment=start["experiment"], storage_url=start["storage"], tracking_uri=tracking.tracking_uri())
    study, _ = storage.create_study(s.storage_url, s.study_name, s.direction,
                                    sampler=lambda: optuna.samplers.RandomSampler(seed=i), pruner=lambda: None,
                                    heartbeat_interval=hs["heartbeat_interval"], grace_period=hs["grace_period"],
                                    max_retry=hs["max_retry"])
    storage.check_study(study, url=s.storage_url, direction=s.direction, metric=s.metric, experiment=s.experiment,
                        base_overrides=s.base_overrides, space_name=s.space_name)
    record = records.StudyRecord(s)
    record.open_parent(study)

    def objective(trial: optuna.Trial) -> float:
        trial.set_user_attr("worker", {"pid": os.getpid(), "parent_run_id": record.parent_run_id})
        return sample_params(trial, s.specs)["model.alpha"]

    study.optimize(objective, n_trials=1)


def _fork_worker(i: int, start: dict[str, str], go: tuple[int, int], log: Path) -> int:
    """Fork worker ``i``: it waits until the pipe ``go`` (read end, write end) is closed by the driver, runs
    :func:`_stress_worker` and exits 0 (1 on an error, its traceback in ``log``). Returns the child's pid."""
    pid = os.fork()
    if pid:
        return pid
    code = 1
    try:
        os.close(go[1])                       # only the driver holds the write end: its close is the go
        fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        sys.stdout = sys.stderr = open(fd, "w", buffering=1, closefd=False)
        import logging
        logging.basicConfig(level=logging.WARNING, stream=sys.stderr, force=True)
        os.read(go[0], 1)                     # blocks until the driver closes the pipe: all start at once
        _stress_worker(i, start)
        code = 0
    except BaseException:  # noqa: BLE001 - the child reports every failure through its log and exit status
        import traceback
        traceback.print_exc()
    finally:
        with contextlib.suppress(Exception):
            sys.stdout.flush()
        os._exit(code)


def start_at_once(spec: str) -> None:
    """The driver process (``python -c``): for each start of the JSON file ``spec``, fork ``N_STARTERS``
    workers that wait at one barrier, release them at once, wait for them; print one JSON line per start.

    The driver imports what a worker needs once (the workers inherit it) and never connects to a store
    itself, so the workers share no connection or socket.
    """
    # imported once, here: the forked workers inherit the modules (else 8 workers import them at once on
    # 2 cores, seconds each); an in-memory study loads Optuna's ORM and migration scripts; no store is touched
    import gc
    import importlib
    import threading

    import optuna
    for name in ("copacc.tracking", "copacc.search.records", "copacc.search.storage", "copacc.search.config",
                 "mlflow.store.tracking.rest_store", "mlflow.store.tracking.sqlalchemy_store",
                 "mlflow.tracking.request_header.registry", "mlflow.utils.rest_utils", "psycopg2",
                 "sqlalchemy.dialects.postgresql"):
        importlib.import_module(name)
    optuna.storages.RDBStorage("sqlite:///:memory:")
    gc.freeze()            # the inherited objects are never collected in a worker (a full pass costs ~0.3 s each)
    # a fork copies only this thread: another one holding a lock (logging, an import) would hang the workers
    assert threading.active_count() == 1, threading.enumerate()
    starts = json.loads(Path(spec).read_text())
    for k, start in enumerate(starts):
        folder = Path(start["dir"])
        folder.mkdir(parents=True, exist_ok=True)
        r, w = os.pipe()
        t0 = time.monotonic()
        pids = [_fork_worker(i, start, (r, w), folder / f"worker-{i}.log") for i in range(N_STARTERS)]
        os.close(r)
        os.close(w)                           # go
        deadline = time.monotonic() + 300
        codes: dict[int, int | None] = dict.fromkeys(pids)
        while any(c is None for c in codes.values()):
            for pid in [p for p, c in codes.items() if c is None]:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    codes[pid] = os.waitstatus_to_exitcode(status)
            if time.monotonic() > deadline:
                for pid in [p for p, c in codes.items() if c is None]:
                    os.kill(pid, 9)
                    os.waitpid(pid, 0)
                break
            time.sleep(0.02)
        print(json.dumps({"start": k, "pids": pids, "codes": [codes[p] for p in pids],
                          "seconds": round(time.monotonic() - t0, 2)}), flush=True)


def _run_starts(tmp: Path, starts: list[dict[str, str]]) -> list[dict[str, Any]]:
    """Run the driver on ``starts``; its JSON line of each start."""
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "starts.json").write_text(json.dumps(starts))
    log = tmp / "driver.log"
    code = "import sys; from tests.run.test_shared_store import start_at_once; start_at_once(sys.argv[1])"
    # no MLflow telemetry: its thread in each worker pops an environment variable while requests iterates
    # over os.environ (KeyError '_MLFLOW_TELEMETRY_SESSION_ID', an MLflow race unrelated to the stores)
    env = _env(tmp / "mlruns", MLFLOW_DISABLE_TELEMETRY="true")
    with _processes([[sys.executable, "-c", code, str(tmp / "starts.json")]], [env], [log]) as procs:
        _wait_all(procs, [log], timeout=600)
    out = [json.loads(line) for line in log.read_text().splitlines() if line.startswith('{"start"')]
    assert len(out) == len(starts), log.read_text()[-3000:]
    return out


@pytest.fixture(scope="module")
def simultaneous_starts(pg: PostgresCluster, server: MlflowServer, workdir: Path) -> dict[str, list[dict[str, Any]]]:
    """Every start of the stress tests, run by one driver process (one import of everything): ``N_STARTS``
    on a new PostgreSQL database each, ``N_STARTS`` on a new SQLite file each (both with the tracking
    server), and one on a new PostgreSQL database with a new MLflow *database* as the tracking URI.

    Returns
    -------
    dict
        ``postgresql``, ``sqlite``, ``mlflow-database``: the starts, each with its ``result`` (the driver's
        line: pids, exit codes, seconds), ``optuna_db`` and ``mlflow_db`` (the databases to read).
    """
    tmp = workdir / "starts"
    kinds: dict[str, list[dict[str, Any]]] = {"postgresql": [], "sqlite": [], "mlflow-database": []}
    for k in range(N_STARTS):
        kinds["postgresql"].append({"storage": pg.create_database(f"stress_pg_{k}"), "optuna_db": f"stress_pg_{k}",
                                    "tracking_uri": server.url, "mlflow_db": "mlflow"})
        db = tmp / f"sqlite-{k}" / "optuna.db"
        kinds["sqlite"].append({"storage": f"sqlite:///{db.as_posix()}", "optuna_db": str(db),
                                "tracking_uri": server.url, "mlflow_db": "mlflow"})
    kinds["mlflow-database"].append({"storage": pg.create_database("stress_pg_direct"), "optuna_db": "stress_pg_direct",
                                     "tracking_uri": pg.create_database("stress_mlflow"), "mlflow_db": "stress_mlflow"})
    starts = [st for sts in kinds.values() for st in sts]
    for n, st in enumerate(starts):
        st.update(experiment=f"stress-{n}", dir=str(tmp / f"start-{n}"))
    for st, result in zip(starts, _run_starts(tmp, starts), strict=True):
        st["result"] = result
    return kinds


def _check_starts(pg: PostgresCluster, starts: Sequence[dict[str, Any]]) -> None:
    """Every worker of every start succeeded (else the first failure's log), and each start's records hold."""
    import sqlite3
    failed = [(st, i) for st in starts for i, c in enumerate(st["result"]["codes"]) if c != 0]
    if failed:
        st, i = failed[0]
        pytest.fail(f"{len(failed)} of {len(starts) * N_STARTERS} workers failed (exit status, None: still running "
                    f"after 300 s), e.g. worker {i} of {st['dir']}:\n"
                    + (Path(st["dir"]) / f"worker-{i}.log").read_text()[-4000:], pytrace=False)
    for st in starts:
        if st["storage"].startswith("sqlite"):
            def optuna_rows(sql: str, args: Sequence, path: str = st["optuna_db"]) -> list[tuple]:
                with contextlib.closing(sqlite3.connect(path)) as conn:
                    return list(conn.execute(sql, args))
        else:
            def optuna_rows(sql: str, args: Sequence, db: str = st["optuna_db"]) -> list[tuple]:
                return pg.query(db, sql.replace("?", "%s"), args)
        _check_start(st, st["result"]["pids"], optuna_rows,
                     lambda sql, args, db=st["mlflow_db"]: pg.query(db, sql, args))


def _check_start(start: dict[str, str], pids: Sequence[int], optuna_rows, mlflow_rows) -> None:
    """One start's records: every trial once in the study (0..N-1, COMPLETE, one per worker); one parent
    run in the experiment, recorded in the study, the one every worker got; no worker had to retry its
    opening (the lock, not the retry, kept them apart)."""
    trials = optuna_rows("SELECT t.number, t.state FROM trials t JOIN studies s ON s.study_id = t.study_id "
                         "WHERE s.study_name = ? ORDER BY t.number", (STRESS_STUDY,))
    assert trials == [(n, "COMPLETE") for n in range(N_STARTERS)], (start["dir"], trials)
    workers = [json.loads(v) for (v,) in optuna_rows("SELECT value_json FROM trial_user_attributes "
                                                     "WHERE key = 'worker'", ())]
    assert sorted(w["pid"] for w in workers) == sorted(pids)                  # one trial per worker
    attrs = dict(optuna_rows("SELECT key, value_json FROM study_user_attributes", ()))

    exp = mlflow_rows("SELECT experiment_id FROM experiments WHERE name = %s", (start["experiment"],))
    assert len(exp) == 1, exp
    runs = mlflow_rows("SELECT r.run_uuid, r.status, t.value FROM runs r LEFT JOIN tags t ON t.run_uuid = r.run_uuid "
                       "AND t.key = 'optuna_study' WHERE r.experiment_id = %s", (exp[0][0],))
    assert len(runs) == 1, f"{len(runs)} parent runs: {runs}"
    parent = runs[0][0]
    assert runs == [(parent, "RUNNING", STRESS_STUDY)]
    assert json.loads(attrs["mlflow_parent_runs"]) == {start["tracking_uri"]: parent}
    assert {w["parent_run_id"] for w in workers} == {parent}
    logs = "".join((Path(start["dir"]) / f"worker-{i}.log").read_text() for i in range(N_STARTERS))
    assert "collided with another process" not in logs


# Each of the three fails on the code before issue 27 (run once, its copacc/ in a scratch checkout of the
# commit before): 11 of the 80 PostgreSQL workers died (5 of the 10 starts; DuplicateTable "studies",
# DuplicateObject "studydirection", UniqueViolation "pg_type_typname_nsp_index"), the first SQLite start made
# 2 parent runs (the lock was each worker's local store folder's), 7 of the 8 workers on the new MLflow
# database died (UniqueViolation in MLflow's migrations).
def test_workers_started_at_once_on_a_new_postgresql_study_share_it(pg: PostgresCluster, simultaneous_starts) -> None:
    """8 workers at the same instant on a new PostgreSQL database, 10 times: every worker opens the study (no
    ``DuplicateTable`` / ``UniqueViolation``), every trial is recorded once, one parent run per search, though
    each worker has a local store folder of its own (as on 8 machines)."""
    _check_starts(pg, simultaneous_starts["postgresql"])


def test_workers_started_at_once_on_a_new_sqlite_study_share_it(pg: PostgresCluster, simultaneous_starts) -> None:
    """The same with the study in a new SQLite file each time (one machine: a file lock beside the database)."""
    _check_starts(pg, simultaneous_starts["sqlite"])


def test_workers_started_at_once_on_a_new_mlflow_database_open_it(pg: PostgresCluster, simultaneous_starts) -> None:
    """The same with a new MLflow *database* as the tracking URI (no server): every worker's first connection
    would run MLflow's schema migrations at once; copacc.tracking.setup serialises them."""
    _check_starts(pg, simultaneous_starts["mlflow-database"])
