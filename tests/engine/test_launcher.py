"""`hydra/launcher=dask`: every job of a sweep on a Dask cluster, one JobReturn per job in order — a task
that raised FAILED with its error (and the worker's traceback), a job whose worker died FAILED with the
KilledWorker after one attempt (hydra.launcher.allowed_failures) — the cluster closed at the end; copacc's sweep through it: one parent, every job a child run."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobStatus
from omegaconf import DictConfig

from copacc.engine.launcher import JobLostError, RemoteTraceback
from tests.conftest import ROOT

#: the tiny app's config: the launcher's config comes from copacc's shipped configs
APP_CONFIG = "x: 0\nhydra:\n  searchpath: [pkg://copacc.conf]\n"


def _task(cfg: DictConfig) -> dict:
    """The tiny app's job: x=2 raises, x=3 kills its worker process (after a line in ``<sweep dir>/attempts.txt``),
    x=6 returns what cannot be pickled, the others report where they ran."""
    t0 = time.time()
    if cfg.x == 2:
        raise ValueError("x = 2 is refused")
    if cfg.x == 3:
        with open(Path(HydraConfig.get().sweep.dir) / "attempts.txt", "a") as fh:
            fh.write(f"{os.getpid()}\n")
        os._exit(7)
    if cfg.x == 6:
        return threading.Lock()
    time.sleep(0.3)
    hc = HydraConfig.get()
    return {"value": cfg.x * 10, "pid": os.getpid(), "num": hc.job.num, "overrides": list(hc.overrides.task),
            "t": (t0, time.time())}


def _launch(tmp: Path, jobs: list[list[str]], *overrides: str):
    """Compose the tiny app's sweep config as Hydra does and run ``jobs`` through the launcher, in this process."""
    from hydra import initialize_config_dir
    from hydra._internal.callbacks import Callbacks
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.plugins import Plugins
    from hydra.types import HydraContext, RunMode

    app = tmp / "app"
    app.mkdir(exist_ok=True)
    (app / "config.yaml").write_text(APP_CONFIG)
    with initialize_config_dir(config_dir=str(app), version_base="1.3", job_name="tiny"):
        hyd = GlobalHydra.instance().hydra
        cfg = hyd.compose_config("config", overrides=[
            "hydra/launcher=dask", f"hydra.sweep.dir={tmp}/sweep", "hydra/hydra_logging=none",
            "hydra/job_logging=none", *overrides], run_mode=RunMode.MULTIRUN)
        ctx = HydraContext(config_loader=hyd.config_loader, callbacks=Callbacks(cfg))
        launcher = Plugins.instance().instantiate_launcher(hydra_context=ctx, task_function=_task, config=cfg)
        return launcher, launcher.launch(jobs, initial_job_idx=0)


def _children() -> list:
    """Processes this test process started and that still run (multiprocessing's resource tracker aside)."""
    import psutil
    kids = psutil.Process().children(recursive=True)
    return [p for p in kids if "resource_tracker" not in " ".join(p.cmdline())]


@pytest.mark.slow   # a local Dask cluster
def test_every_job_comes_back_in_order_failed_ones_with_their_error(tmp_path, monkeypatch) -> None:
    before = {p.pid for p in _children()}
    jobs = [[f"x={x}"] for x in (1, 2, 3, 4, 5, 6)]
    # a dead worker fails its job at once (hydra.launcher.allowed_failures: 0, the default: Dask's own
    # default would re-run it on 3 more workers); 2 threads per worker process, yet one job at a time in each
    launcher, rets = _launch(tmp_path, jobs, "hydra.launcher.threads_per_worker=2")
    assert type(launcher).__module__ == "hydra_plugins.copacc_dask_launcher.dask_launcher"
    assert [r.status for r in rets] == [JobStatus.COMPLETED, JobStatus.FAILED, JobStatus.FAILED,
                                        JobStatus.COMPLETED, JobStatus.COMPLETED, JobStatus.FAILED]
    assert [list(r.overrides) for r in rets] == jobs
    ok = [rets[i].return_value for i in (0, 3, 4)]
    assert [o["value"] for o in ok] == [10, 40, 50]
    assert [o["num"] for o in ok] == [0, 3, 4] and [o["overrides"] for o in ok] == [["x=1"], ["x=4"], ["x=5"]]
    assert all(o["pid"] != os.getpid() for o in ok)            # on the workers, not here
    by_pid: dict[int, list] = {}
    for o in ok:
        by_pid.setdefault(o["pid"], []).append(o["t"])
    for spans in by_pid.values():                              # one job at a time in a worker process
        spans.sort()
        assert all(a[1] <= b[0] for a, b in zip(spans, spans[1:])), spans
    err = rets[1]._return_value                                # the task's own exception, its traceback attached
    assert type(err) is ValueError and str(err) == "x = 2 is refused"
    assert isinstance(err.__cause__, RemoteTraceback) and "in _task" in err.__cause__.tb
    with pytest.raises(ValueError, match="x = 2 is refused"):
        _ = rets[1].return_value                              # what Hydra's sweeper does with it
    lost = rets[2]._return_value                               # the worker died: the job is not lost
    assert isinstance(lost, JobLostError) and "job #2 (x=3)" in str(lost) and "KilledWorker" in str(lost)
    assert len((tmp_path / "sweep" / "attempts.txt").read_text().split()) == 1    # attempted once
    unsent = rets[5]._return_value                             # ran, but its value cannot come back
    assert isinstance(unsent, JobLostError) and "cannot be sent back" in str(unsent) and "lock" in str(unsent)
    assert (tmp_path / "sweep" / "4" / ".hydra" / "overrides.yaml").read_text().strip() == "- x=5"
    assert {p.pid for p in _children()} <= before             # the local cluster is closed


def test_a_job_whose_config_does_not_compose_fails_without_a_cluster(tmp_path, monkeypatch) -> None:
    from copacc.engine import engine

    def no_cluster(self):
        raise AssertionError("a cluster was started for no job")
    monkeypatch.setattr(engine.Engine, "__enter__", no_cluster)
    _, rets = _launch(tmp_path, [["nope=1"]])
    assert [r.status for r in rets] == [JobStatus.FAILED] and rets[0].overrides == ["nope=1"]
    assert "nope" in str(rets[0]._return_value)


def test_the_launcher_rejects_a_bad_worker_count() -> None:
    from copacc.engine.launcher import DaskLauncher
    with pytest.raises(ValueError, match="'hydra.launcher.n_workers': 0"):
        DaskLauncher(n_workers=0)
    with pytest.raises(ValueError, match="'hydra.launcher.threads_per_worker': True"):
        DaskLauncher(threads_per_worker=True)
    with pytest.raises(ValueError, match="'hydra.launcher.allowed_failures': -1, expected an integer >= 0"):
        DaskLauncher(allowed_failures=-1)


@pytest.mark.parametrize(("overrides", "expected"), [((), 0), (("hydra.launcher.allowed_failures=2",), 2)])
def test_the_launchers_allowed_failures_reaches_the_cluster(tmp_path, monkeypatch, overrides, expected) -> None:
    """The engine the launcher starts gets hydra.launcher.allowed_failures (0 by default: a job whose worker
    died is attempted once); the cluster itself is not started here."""
    from copacc.engine import engine
    seen: list[int] = []

    def no_cluster(self):
        seen.append(self.allowed_failures)
        raise RuntimeError("no cluster in this test")
    monkeypatch.setattr(engine.Engine, "__enter__", no_cluster)
    with pytest.raises(RuntimeError, match="no cluster in this test"):
        _launch(tmp_path, [["x=1"]], *overrides)
    assert seen == [expected]


@pytest.mark.slow   # a local Dask cluster
def test_a_hydra_app_sweeps_on_the_dask_launcher_from_the_command_line(tmp_path) -> None:
    """`--multirun ... hydra/launcher=dask` of any Hydra app: Hydra finds the plugin and copacc's config,
    reports the failed job with the worker's traceback, and the other job runs."""
    (tmp_path / "config.yaml").write_text(APP_CONFIG)
    (tmp_path / "app.py").write_text(textwrap.dedent("""
        import os
        import hydra

        @hydra.main(version_base="1.3", config_path=".", config_name="config")
        def main(cfg):
            if cfg.x == 2:
                raise ValueError("x = 2 is refused")
            print(f"job x={cfg.x} in process {os.getpid()} of parent {os.getppid()}")

        if __name__ == "__main__":
            print(f"launcher process {os.getpid()}")
            main()
    """))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}     # the checkout's hydra_plugins (installed: on the path anyway)
    r = subprocess.run([sys.executable, "app.py", "--multirun", "x=1,2", "hydra/launcher=dask",
                        "hydra.launcher.n_workers=2", f"hydra.sweep.dir={tmp_path}/sweep"],
                       cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    out = r.stdout + r.stderr
    assert r.returncode == 1, out[-3000:]
    assert "Dask launcher: 2 job(s) on a local Dask cluster of 2 worker process(es)" in out
    assert "job x=1 in process" in out and "job #1 FAILED: ValueError: x = 2 is refused" in out   # a completed job: silent
    launcher_pid = int(out.split("launcher process ")[1].split()[0])
    job_pid = int(out.split("job x=1 in process ")[1].split()[0])
    assert job_pid != launcher_pid
    assert "Error executing job with overrides: ['x=2']" in r.stderr
    assert "RemoteTraceback" in r.stderr and "in run_job" in r.stderr   # the worker's traceback
    assert "Start Nanny" not in out                   # Dask's INFO lines stay out of the console


# --- copacc's sweep on the Dask launcher -----------------------------------------------------------
#: a twin small enough for a 3-fold CV of the baselines (2 + 12 + 10 events): the data take ~1 min
TINY = ["twin.trips.trip1.n_events=2", "twin.trips.trip2.n_events=12", "twin.trips.trip3.n_events=10",
        "twin.logger.formats=[parquet]", "n_jobs=1", "progress=false"]


def _expected_keys() -> set[str]:
    from copacc.evaluate.metrics import PROFILE_METRICS
    from copacc.evaluate.scoring import DIST_METRICS
    return {f"test/{s}/{m}" for s in ("all", "override", "manual") for m in (*PROFILE_METRICS, *DIST_METRICS)} | {
        "test/all/n_events", "test/override/n_events", "test/manual/n_events"}


@pytest.mark.slow
def test_a_copacc_sweep_on_the_dask_launcher_records_every_job_under_one_parent(tmp_path, monkeypatch) -> None:
    """mean and ridge x (n_repeats=1, invalid n_repeats=0) on 2 local workers: 2 FINISHED and 2 FAILED
    children of one parent, which counts them and names the failed jobs."""
    env = {**os.environ, "COPACC_MLRUNS": str(tmp_path / "mlruns"), "COLUMNS": "160"}
    r = subprocess.run([sys.executable, "-m", "copacc.cli.train", "--multirun", f"cache_dir={tmp_path}/cache",
                        f"hydra.sweep.dir={tmp_path}/sweep", "experiment_name=sweep", *TINY,
                        "experiment=baseline/mean,baseline/ridge", "protocol=cv", "protocol.n_folds=3",
                        "protocol.n_repeats=1,0", "hydra/launcher=dask", "hydra.launcher.n_workers=2"],
                       cwd=ROOT, capture_output=True, text=True, env=env, timeout=900)
    log = r.stdout + r.stderr
    assert r.returncode == 1, log[-3000:]            # the sweep's summary reports the failed jobs, exit status 1

    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "mlruns"))
    from mlflow.tracking import MlflowClient

    from copacc import tracking
    runs = MlflowClient(tracking.tracking_uri()).search_runs([tracking.setup("sweep")], max_results=100)
    parents = [x for x in runs if "mlflow.parentRunId" not in x.data.tags]
    assert len(parents) == 1, log[-3000:]
    parent = parents[0]
    children = [x for x in runs if x.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    assert len(children) == len(runs) - 1 == 4, log[-3000:]
    ok = [c for c in children if c.info.status == "FINISHED"]
    failed = [c for c in children if c.info.status == "FAILED"]
    assert len(ok) == 2 and len(failed) == 2
    assert {c.data.tags["choice.experiment"] for c in ok} == {"baseline/mean", "baseline/ridge"}
    assert all({k for k in c.data.metrics if k.startswith("test/")} == _expected_keys() for c in ok)
    for c in failed:                                 # the invalid value, named with its config key
        assert "protocol.n_repeats" in c.data.tags["error"] and c.data.params["protocol.n_repeats"] == "0"
    pid = lambda run: run.data.tags["copacc.process"].split(":")[2]
    assert pid(parent) not in {pid(c) for c in children}      # the jobs ran in the workers
    t = parent.data.tags
    assert t["launcher"] == "DaskLauncher" and parent.info.status == "FAILED"
    assert (t["n_jobs"], t["n_finished"], t["n_failed"]) == ("4", "2", "2")
    assert sorted(t["failed_job_nums"].split(",")) == sorted(c.data.tags["job_num"] for c in failed)
    assert "sweep: 4 of 4 job(s) — 2 trained, 0 reused, 2 failed" in log
    # one line per job, the app's: a failed training job is recorded and returns (no launcher FAILED, no traceback)
    assert sum(f"[{n}/4] FAILED " in log for n in range(1, 5)) == 2 and sum(f"[{n}/4] FINISHED " in log for n in range(1, 5)) == 2
    assert "Traceback" not in log and "job #0 COMPLETED" not in log
