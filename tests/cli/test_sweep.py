"""`python -m copacc.cli.train --multirun ...`: one MLflow parent run per sweep, every job a child run with
the same metric keys; a crashed job is a FAILED child with its error and the other jobs still run."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from copacc.evaluate.metrics import PROFILE_METRICS
from tests.cli.test_train_app import MID
from tests.conftest import ROOT

DATA = [o for o in MID if not o.startswith("model.")]      # the small twin, for any model
EXPECTED = {f"test/{s}/{m}" for s in ("all", "override") for m in PROFILE_METRICS} | {
    "test/all/n_events", "test/override/n_events"}

# keys every ProfilePredictor logs; the hybrid adds classification, centroid_ and oracle_ keys
HYBRID_ONLY = ("/accuracy", "/precision_macro", "/recall_macro", "/f1_macro", "centroid_", "oracle_",
               "/k", "silhouette_k", "ari_intent")


def _sweep(tmp, *args: str, timeout: int = 900, experiment: str | None = "sweep"):
    env = {**os.environ, "COPACC_MLRUNS": str(tmp / "mlruns"), "COLUMNS": "160"}
    name = [f"experiment_name={experiment}"] if experiment else []
    cmd = [sys.executable, "-m", "copacc.cli.train", "--multirun", f"cache_dir={tmp}/cache",
           f"hydra.sweep.dir={tmp}/sweep", *name, *DATA, *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env, timeout=timeout)


def _runs(tmp, monkeypatch, experiment: str = "sweep"):
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp / "mlruns"))
    from mlflow.tracking import MlflowClient

    from copacc import tracking
    exp_id = tracking.setup(experiment)
    return MlflowClient(tracking.tracking_uri()).search_runs([exp_id], max_results=1000)


def _shared_keys(metrics: dict) -> set[str]:
    return {k for k in metrics if k.startswith("test/") and not any(h in k for h in HYBRID_ONLY)}


def test_sweep_with_a_crashed_job(tmp_path, monkeypatch) -> None:
    # experiment files name their own MLflow experiment ("baseline"); a sweep keeps its jobs in the
    # sweep's experiment (here the root default) so the UI groups them under the parent
    r = _sweep(tmp_path, "experiment=baseline/mean,baseline/knn", "protocol.n_folds=1,5", experiment=None)
    runs = _runs(tmp_path, monkeypatch, "default")
    parents = [x for x in runs if "mlflow.parentRunId" not in x.data.tags]
    children = [x for x in runs if "mlflow.parentRunId" in x.data.tags]
    assert len(parents) == 1 and len(children) == 4, r.stderr[-3000:]
    parent = parents[0]
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parent.info.run_id}
    failed = [c for c in children if c.info.status == "FAILED"]
    ok = [c for c in children if c.info.status == "FINISHED"]
    assert len(failed) == 2 and len(ok) == 2
    for c in failed:                                   # the invalid n_folds, named with its config key
        assert "protocol.n_folds" in c.data.tags["error"] and c.data.params["protocol.n_folds"] == "1"
    assert parent.data.tags["n_failed"] == "2" and parent.data.tags["n_jobs"] == "4"
    # the jobs after the first failure ran: job 0 failed, jobs 1..3 exist
    assert sorted(c.data.tags["job_num"] for c in children) == ["0", "1", "2", "3"]
    assert _shared_keys(ok[0].data.metrics) == _shared_keys(ok[1].data.metrics) == EXPECTED
    assert {"test/all/mse", "test/override/peak_accel_err", "test/override/dtw"} <= set(ok[0].data.metrics)
    assert r.returncode != 0          # Hydra reports the failed jobs at the end of the sweep


@pytest.mark.slow
def test_model_sweep_with_the_joblib_launcher(tmp_path, monkeypatch) -> None:
    """The issue's sweep, small: model=hybrid,gpr,gmr,mlp,knn seed=0,1 on 2 processes."""
    r = _sweep(tmp_path, "model=hybrid,gpr,gmr,mlp,knn", "seed=0,1", "hydra/launcher=joblib",
               "hydra.launcher.n_jobs=2", timeout=1500)
    assert r.returncode == 0, r.stderr[-3000:]
    runs = _runs(tmp_path, monkeypatch)
    children = [x for x in runs if "mlflow.parentRunId" in x.data.tags]
    assert len(children) == 10 and all(c.info.status == "FINISHED" for c in children)
    assert len({c.data.tags["mlflow.parentRunId"] for c in children}) == 1
    keys = [_shared_keys(c.data.metrics) for c in children]
    assert all(k == EXPECTED for k in keys)
    fams = {c.data.tags["family"] for c in children}
    assert fams == {"HybridProfilePredictor", "GprProfile", "GmrProfile", "MlpProfile", "KnnProfile"}
