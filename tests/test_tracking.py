"""copacc.tracking against a throw-away SQLite store (``COPACC_MLRUNS`` = tmp_path)."""

from __future__ import annotations

import logging
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mlflow
import numpy as np
import pandas as pd
import pytest
import torch
from mlflow import MlflowClient
from sklearn.linear_model import Ridge

from copacc import tracking


def _artifact_paths(client: MlflowClient, run_id: str, path: str | None = None) -> set[str]:
    out = set()
    for f in client.list_artifacts(run_id, path):
        out |= _artifact_paths(client, run_id, f.path) if f.is_dir else {f.path}
    return out


def test_store_is_sqlite_under_env_folder(fresh_store: Path) -> None:
    store = fresh_store
    assert not store.exists()
    assert tracking.store_dir() == store.resolve() and store.is_dir()  # created on demand
    assert not (store / "mlflow.db").exists()
    uri = tracking.tracking_uri()
    assert uri.startswith("sqlite:///") and uri.endswith("/mlflow.db")
    exp_id = tracking.setup("store-check")
    assert (store / "mlflow.db").is_file()
    assert mlflow.get_tracking_uri() == uri
    exp = MlflowClient(uri).get_experiment(exp_id)
    assert exp.name == "store-check"
    assert exp.artifact_location == (store.resolve() / "artifacts" / "store-check").as_uri()
    assert tracking.setup("store-check") == exp_id  # idempotent
    assert uri in tracking.ui_command()


def test_run_logs_params_metrics_and_artifacts(store: Path, tmp_path: Path,
                                               caplog: pytest.LogCaptureFixture) -> None:
    cfg = {"model": {"family": "ridge", "alpha": 0.5, "layers": [32, 16]},
           "data": {"trips": ["t1", "t2"], "note": "x" * 7000},
           "seed": 0}
    fig_path = tmp_path / "curve.png"
    fig, ax = plt.subplots(figsize=(1, 1))
    ax.plot([0, 1], [0, 1])
    fig.savefig(fig_path, dpi=20)
    plt.close(fig)
    hydra_dir = tmp_path / "out" / ".hydra"
    hydra_dir.mkdir(parents=True)
    (hydra_dir / "config.yaml").write_text("seed: 0\n")
    (hydra_dir / "overrides.yaml").write_text("[]\n")
    table = pd.DataFrame({"event": [1, 2], "mse": [0.1, 0.2]})

    tags = tracking.standard_tags("fp123", "ridge")
    with caplog.at_level(logging.WARNING, logger="copacc.tracking"):
        with tracking.start_run("logging", run_name="r1", tags=tags) as run:
            tracking.log_params(cfg)
            tracking.log_metrics({"test/override/mse": 0.25, "val/all/mae": 1.5, "test/override/r2": math.nan,
                                  "val/all/max": float("inf")}, step=3)
            tracking.log_figure(fig_path)
            tracking.log_table(table, "per_event")
            tracking.log_dir(hydra_dir, ".hydra")
    assert "test/override/r2" in caplog.text and "val/all/max" in caplog.text

    client = MlflowClient(tracking.tracking_uri())
    r = client.get_run(run.info.run_id)
    assert r.info.status == "FINISHED"
    p = r.data.params
    assert len(p) == 6
    assert p["model.alpha"] == "0.5" and p["model.layers"] == "[32, 16]" and p["data.trips"] == '["t1", "t2"]'
    assert len(p["data.note"]) == tracking.MAX_PARAM_VALUE_LENGTH
    assert p["data.note"].endswith("…[truncated]")
    assert r.data.metrics == {"test/override/mse": 0.25, "val/all/mae": 1.5}
    assert [m.step for m in client.get_metric_history(r.info.run_id, "test/override/mse")] == [3]
    assert r.data.tags["family"] == "ridge" and r.data.tags["dataset_fingerprint"] == "fp123"
    assert r.data.tags["copacc_version"] and r.data.tags["git_commit"]
    assert r.data.tags["mlflow.runName"] == "r1"
    assert _artifact_paths(client, r.info.run_id) == {
        "figures/curve.png", "tables/per_event.csv", ".hydra/config.yaml", ".hydra/overrides.yaml"}
    back = pd.read_csv(client.download_artifacts(r.info.run_id, "tables/per_event.csv", str(tmp_path)))
    pd.testing.assert_frame_equal(back, table)


def test_log_params_batches_over_100(store: Path) -> None:
    cfg = {"grid": {f"p{i:03d}": i for i in range(250)}}
    with tracking.start_run("batches") as run:
        tracking.log_params(cfg)
    params = MlflowClient(tracking.tracking_uri()).get_run(run.info.run_id).data.params
    assert len(params) == 250 and params["grid.p249"] == "249"


def test_nested_runs_and_failed_child(store: Path) -> None:
    with tracking.start_run("sweep", run_name="parent") as parent:
        pid = parent.info.run_id
        with tracking.start_run("sweep", run_name="job-0", nested=True) as c0:
            tracking.log_metrics({"test/all/mse": 1.0})
        with pytest.raises(ValueError, match="diverged"):
            with tracking.start_run("sweep", run_name="job-1", parent_run_id=pid) as c1:
                raise ValueError("training diverged")
        assert mlflow.active_run().info.run_id == pid  # the parent is still the active run
    # a job in another process: no active run, only the parent's id
    with tracking.start_run("sweep", run_name="job-2", parent_run_id=pid) as c2:
        pass

    client = MlflowClient(tracking.tracking_uri())
    for c in (c0, c1, c2):
        assert client.get_run(c.info.run_id).data.tags["mlflow.parentRunId"] == pid
    failed = client.get_run(c1.info.run_id)
    assert failed.info.status == "FAILED"
    assert failed.data.tags["error"] == "ValueError: training diverged"
    assert "error.txt" in _artifact_paths(client, c1.info.run_id)
    assert client.get_run(c0.info.run_id).info.status == "FINISHED"
    assert client.get_run(c2.info.run_id).info.status == "FINISHED"
    assert client.get_run(pid).info.status == "FINISHED"
    assert "mlflow.parentRunId" not in client.get_run(pid).data.tags
    assert mlflow.active_run() is None


class RidgeProfilePredictor:
    """A scikit-learn-like profile predictor: Ridge to a (N, 5) profile."""

    def __init__(self, alpha: float = 1.0) -> None:
        self.alpha = alpha

    def fit(self, X: np.ndarray, Y: np.ndarray) -> RidgeProfilePredictor:
        self.model_ = Ridge(alpha=self.alpha).fit(X, Y)
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        return self.model_.predict(X)


class TorchProfilePredictor:
    """A tiny torch module behind a numpy ``predict``."""

    def __init__(self, n_in: int, n_out: int) -> None:
        torch.manual_seed(0)
        self.net = torch.nn.Sequential(torch.nn.Linear(n_in, 8), torch.nn.Tanh(), torch.nn.Linear(8, n_out))

    def predict(self, X: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.net(torch.as_tensor(np.asarray(X, dtype=np.float32))).numpy()


def test_log_predictor_round_trip(store: Path) -> None:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(20, 3))
    Y = X @ rng.normal(size=(3, 5))
    ridge = RidgeProfilePredictor(0.1).fit(X, Y)
    net = TorchProfilePredictor(3, 5)
    with tracking.start_run("models") as run:
        uri_ridge = tracking.log_predictor(ridge, name="ridge", input_example=X[:2])
        uri_net = tracking.log_predictor(net, name="net")

    loaded = tracking.load_predictor(uri_ridge)
    out = loaded.predict(X)
    assert out.shape == (20, 5) and out.dtype == np.float64
    np.testing.assert_array_equal(out, ridge.predict(X))
    out_net = tracking.load_predictor(uri_net).predict(pd.DataFrame(X, columns=["a", "b", "c"]))
    assert out_net.shape == (20, 5) and out_net.dtype == np.float64
    np.testing.assert_array_equal(out_net, net.predict(X).astype(np.float64))
    # the runs:/ form resolves to the same logged model
    np.testing.assert_array_equal(tracking.load_predictor(f"runs:/{run.info.run_id}/net").predict(X), out_net)

    reqs = Path(mlflow.pyfunc.get_model_dependencies(uri_net)).read_text()
    for dist in ("numpy==", "scikit-learn==", "torch==", "cloudpickle==", "pandas=="):
        assert dist in reqs
    assert "+cpu" not in reqs


def test_flatten_omegaconf_and_edge_cases() -> None:
    from omegaconf import OmegaConf

    cfg = OmegaConf.create({"model": {"hidden": [64, {"drop": 0.1}], "opt": {}}, "name": None, "tag": "a/b"})
    assert tracking.flatten(cfg) == {"model.hidden": '[64, {"drop": 0.1}]', "model.opt": "{}",
                                     "name": "None", "tag": "a/b"}
    assert tracking.flatten({"a": "x" * 6000}) == {"a": "x" * 6000}  # at the limit: untouched


_SETUP_SCRIPT = """
import sys
from copacc import tracking
print(tracking.setup(sys.argv[1]))
"""


@pytest.mark.slow   # concurrent subprocesses
def test_setup_concurrent_processes(fresh_store: Path) -> None:
    """Two processes creating the same experiment in a new store get the same id."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "COPACC_MLRUNS": str(fresh_store)}
    procs = [subprocess.Popen([sys.executable, "-c", _SETUP_SCRIPT, "race"], env=env, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    outs = [p.communicate(timeout=60) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [err[-2000:] for _, err in outs]
    ids = {out.strip().splitlines()[-1] for out, _ in outs}
    assert len(ids) == 1
    tracking.setup("race")
    exps = MlflowClient(tracking.tracking_uri()).search_experiments()
    assert sorted(e.name for e in exps) == ["Default", "race"]


def test_a_dataset_input_is_logged_under_the_store_lock(store: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """MLflow's SQL store checks for a data set, then inserts it: two sweep jobs logging the same one at
    once fail on its UNIQUE constraint (seen in a 75-job sweep). copacc holds the store lock meanwhile."""
    import fcntl
    held = []
    real = mlflow.log_input

    def probe(ds, context=None):
        with open(store / ".copacc-setup.lock", "a+") as fh:          # another holder would block here
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                fcntl.flock(fh, fcntl.LOCK_UN)
                held.append(False)
            except BlockingIOError:
                held.append(True)
        return real(ds, context=context)

    monkeypatch.setattr(mlflow, "log_input", probe)
    frame = pd.DataFrame({"trip": ["a", "b"], "x": [1.0, 2.0]})
    with tracking.start_run("datasets"):
        tracking.log_dataset(frame, "twin-test", "0" * 40, "data/cache/x")
    assert held == [True]


def test_params_name_classes_not_import_paths_and_leave_out_hydra_plumbing(tmp_path, monkeypatch) -> None:
    """A compare plot's axis shows a param's value: ``copacc.zoo.…`` for every ``_target_`` told nothing."""
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "mlruns"))
    from mlflow.tracking import MlflowClient

    from copacc import tracking
    with tracking.start_run("params") as run:
        tracking.log_params({"config": "paper · seed 0", "model": {
            "_target_": "copacc.zoo.pipeline.HybridPredictor", "_convert_": "all",
            "decoder": {"_target_": "copacc.zoo.decoders.RidgeDecoder", "alpha": 1.0}}})
    got = MlflowClient(tracking.tracking_uri()).get_run(run.info.run_id).data.params
    assert got == {"config": "paper · seed 0", "model.class": "HybridPredictor",
                   "model.decoder.class": "RidgeDecoder", "model.decoder.alpha": "1.0"}
