"""How runs end: SIGTERM ends a run KILLED with the signal, a half-logged model never stays PENDING, a run
whose process was killed -9 is found and ended KILLED, a sweep's parent counts what happened to its jobs,
and two sweeps never share a folder or a parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from mlflow import MlflowClient
from mlflow.entities import LoggedModelStatus

from copacc import tracking
from copacc.run import sweep

# A process started from a pytest-xdist worker inherits SIGINT *ignored* (and Python then keeps it
# ignored); the held run restores the interpreter's default, as in a terminal, where Ctrl-C arrives.
_HOLD = textwrap.dedent("""
    import signal, sys, time
    signal.signal(signal.SIGINT, signal.default_int_handler)
    from copacc import tracking
    with tracking.signals_as_exceptions():
        with tracking.start_run("life", run_name="held") as run:
            print(run.info.run_id, flush=True)
            time.sleep(120)
""")


def _hold_a_run(store: Path) -> tuple[subprocess.Popen, str]:
    env = {**os.environ, "COPACC_MLRUNS": str(store)}
    p = subprocess.Popen([sys.executable, "-c", _HOLD], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         env=env)
    run_id = p.stdout.readline().strip()
    assert run_id, p.stderr.read()
    return p, run_id


def _client() -> MlflowClient:
    return MlflowClient(tracking.tracking_uri())


@pytest.mark.slow   # signals to a subprocess
def test_sigterm_ends_the_run_killed_with_the_signal(store: Path) -> None:
    p, run_id = _hold_a_run(store)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=60)
    assert p.returncode != 0 and "RunTerminated: terminated by SIGTERM" in err
    run = _client().get_run(run_id)
    assert run.info.status == "KILLED"
    assert run.data.tags["killed_by"] == "SIGTERM" and "SIGTERM" in run.data.tags["error"]


@pytest.mark.slow   # signals to a subprocess
def test_sigint_ends_the_run_killed(store: Path) -> None:
    p, run_id = _hold_a_run(store)
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    run = _client().get_run(run_id)
    assert (run.info.status, run.data.tags["killed_by"]) == ("KILLED", "SIGINT")


@pytest.mark.slow   # signals to a subprocess
def test_kill_9_leaves_a_running_run_that_the_runs_command_finds_and_ends(store: Path) -> None:
    p, run_id = _hold_a_run(store)
    alive = tracking.stale_runs(["life"])
    assert alive.set_index("run_id").loc[run_id, "alive"] == True  # noqa: E712 - a numpy bool
    p.kill()
    p.wait(timeout=30)
    assert _client().get_run(run_id).info.status == "RUNNING"          # nobody could end it
    from copacc.cli.runs import main
    listed = main(["--experiment", "life"])
    assert listed.set_index("run_id").loc[run_id, "alive"] == False  # noqa: E712
    assert _client().get_run(run_id).info.status == "RUNNING"          # listing alone changes nothing
    main(["--experiment", "life", "--mark-killed"])
    run = _client().get_run(run_id)
    assert run.info.status == "KILLED" and "process ended" in run.data.tags["error"]
    assert tracking.stale_runs(["life"]).empty
    with pytest.raises(SystemExit, match="no MLflow experiment named"):
        main(["--experiment", "nope"])


def test_a_run_that_fails_leaves_no_pending_model(store: Path) -> None:
    client = _client()
    with pytest.raises(RuntimeError, match="in the middle"):
        with tracking.start_run("life") as run:
            model = client.create_logged_model(run.info.experiment_id, source_run_id=run.info.run_id, name="m")
            assert client.get_logged_model(model.model_id).status == LoggedModelStatus.PENDING
            raise RuntimeError("in the middle of logging the model")
    assert client.get_logged_model(model.model_id).status == LoggedModelStatus.FAILED
    assert client.get_run(run.info.run_id).info.status == "FAILED"


# --------------------------------------------------------------------------------------------
# sweeps
# --------------------------------------------------------------------------------------------
def _parent(experiment: str, sweep_id: str, n_jobs: int = 2):
    def make() -> sweep.SweepParent:
        return sweep.SweepParent(tracking.create_run(experiment, tags={"sweep": "multirun"}), experiment, n_jobs,
                                 sweep_id)
    return make


def test_a_folder_of_a_running_sweep_is_refused_and_an_ended_one_is_archived(store: Path, tmp_path: Path) -> None:
    d = tmp_path / "sweep"
    a = sweep.claim_sweep_dir(d, "aaa", _parent("s", "aaa"))
    sweep.write_job_record(d, sweep.JobRecord(0, "x", "FINISHED", "a", 1.0))
    with pytest.raises(sweep.SweepFolderError, match="belongs to sweep aaa"):
        sweep.claim_sweep_dir(d, "bbb", _parent("s", "bbb"))
    assert sweep.read_parent(d) == a                                  # untouched
    tracking.end_run(a.run_id, "FINISHED")
    b = sweep.claim_sweep_dir(d, "bbb", _parent("s", "bbb"))
    assert sweep.read_parent(d) == b and sweep.read_job_records(d) == []     # the old jobs are not this sweep's
    assert sweep.read_parent(d / "previous" / "aaa") == a
    assert [r.job_num for r in sweep.read_job_records(d / "previous" / "aaa")] == [0]


def test_a_job_never_joins_another_sweeps_parent(store: Path, tmp_path: Path) -> None:
    d = tmp_path / "sweep"
    p = sweep.claim_sweep_dir(d, "mine", _parent("s", "mine"))
    assert sweep.parent_of_job(d, "mine") == p
    with pytest.raises(sweep.SweepFolderError, match="belongs to sweep theirs.*records sweep mine"):
        sweep.parent_of_job(d, "theirs")
    assert sweep.parent_of_job(tmp_path / "elsewhere", "theirs") is None


def _child(parent: sweep.SweepParent, job: int, pid: int | None = None) -> str:
    tags = {"mlflow.parentRunId": parent.run_id, "job_num": job, "config_label": f"job{job}"}
    rid = tracking.create_run(parent.experiment, tags=tags)
    if pid is not None:                 # the run of a process that is gone
        tracking.set_tags({tracking.TAG_PROCESS: tracking.process_tag(pid)}, run_id=rid)
    return rid


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_sweep_with_a_dead_worker_ends_failed_with_every_job_counted(store: Path, tmp_path: Path) -> None:
    d = tmp_path / "sweep"
    parent = sweep.claim_sweep_dir(d, "sw", _parent("s", "sw", n_jobs=4))
    ok = _child(parent, 0)
    tracking.end_run(ok, "FINISHED")
    sweep.write_job_record(d, sweep.JobRecord(0, ok, "FINISHED", "job0", 1.0, metric=0.5))
    sweep.write_job_record(d, sweep.JobRecord(1, "", "FAILED", "job1", 1.0, error="ValueError: bad", seed=7))
    zombie = _child(parent, 2, pid=_dead_pid())          # its worker was killed: no record, still RUNNING
    end = sweep.finish_sweep(parent, d, 3.0)             # job 3 never ran
    lines = end.lines
    run = _client().get_run(zombie)
    assert run.info.status == "KILLED" and "ended without ending the run" in run.data.tags["error"]
    p = _client().get_run(parent.run_id)
    t = p.data.tags
    assert p.info.status == "FAILED"
    assert (t["n_jobs"], t["n_finished"], t["n_failed"], t["n_killed"], t["n_never_ran"]) == ("4", "1", "1", "1", "1")
    assert end.status == "FAILED"
    # named as the console names them: from 1, label and seed (Hydra's numbers, as the child runs' job_num tags, apart)
    assert t["failed_jobs"] == "[2/4] job1 · seed 7 (FAILED); [3/4] job2 (KILLED)" and t["failed_job_nums"] == "1,2"
    text = "\n".join(lines)
    assert "1 killed" in text and "1 never ran" in text and "sweep: [3/4] KILLED job2 — " in text
    assert "sweep: [2/4] FAILED job1 · seed 7 — ValueError: bad" in text and "run the same command" in text
    assert t["mlflow.note.content"] == "\n\n".join(lines)         # the UI's description of the parent: the summary


def test_an_interrupted_sweep_ends_killed(store: Path, tmp_path: Path) -> None:
    d = tmp_path / "sweep"
    parent = sweep.claim_sweep_dir(d, "sw", _parent("s", "sw", n_jobs=1))
    sweep.finish_sweep(parent, d, 1.0, interrupted="SIGTERM")
    p = _client().get_run(parent.run_id)
    assert p.info.status == "KILLED" and p.data.tags["interrupted_by"] == "SIGTERM"
    assert p.data.tags["n_never_ran"] == "1"


def test_a_sweep_where_nothing_finished_says_so(store: Path, tmp_path: Path) -> None:
    d = tmp_path / "sweep"
    parent = sweep.claim_sweep_dir(d, "sw", _parent("s", "sw", n_jobs=1))
    rid = _child(parent, 0)
    tracking.set_tags({"error": "ValueError: no data"}, run_id=rid)
    tracking.end_run(rid, "FAILED")
    end = sweep.finish_sweep(parent, d, 1.0)
    assert "sweep: no leaderboard — no job finished" in end.lines and end.status == "FAILED"
    from copacc.cli.leaderboard import main
    with pytest.raises(SystemExit) as exc:
        main(["--experiment", "s", "--out", str(tmp_path / "board")])
    msg = str(exc.value)
    assert "no FINISHED run" in msg and "FAILED" in msg and "ValueError: no data" in msg
