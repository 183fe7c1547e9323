"""The fleet job (copacc.run.fleet / copacc.cli.fleet) on a small twin fleet: every driver scored
under the three variants with the training run's metric names, one MLflow child per driver, a
rerun reuses every driver, a failing driver is recorded and does not stop the job, a crashed job
(the whole process group killed) recomputes only the missing drivers on the Dask engine."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from tests.conftest import ROOT

#: 6 drivers, 2 + 24 + 24 events each (about 40 training-mode events per driver)
FLEET = ["twin.n_drivers=6", "twin.trips.trip1.n_events=2", "twin.trips.trip2.n_events=24",
         "twin.trips.trip3.n_events=24", "twin.logger.formats=[parquet]", "twin.logger.write_truth_state=false",
         "n_jobs=1", "progress=false", "fleet.population_folds=3", "fleet.sizes=[5,10]", "fleet.n_boot=200",
         "engine.progress=false"]


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fleet-cache")


def _cfg(cache: Path, *extra: str):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("fleet", overrides=[f"cache_dir={cache}", *FLEET, *extra])


def _runs(experiment: str = "fleet"):
    from copacc import tracking
    return tracking.runs_frame(experiment)


@pytest.mark.slow   # a fleet job run twice
def test_every_driver_gets_three_variants_and_a_child_run_and_a_rerun_reuses_them(cache, tmp_path, monkeypatch):
    from copacc.evaluate.metrics import PROFILE_METRICS
    from copacc.run.fleet import run_fleet
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "mlruns"))
    cfg = _cfg(cache, "model=ridge", "engine=serial", f"fleet.task_dir={tmp_path / 'tasks'}")
    out = run_fleet(cfg)
    from copacc.run.data import get_eventset
    es = get_eventset(cfg, quiet=True)[0]
    n_events = {d: int(((es.driver == d) & np.isin(es.mode, ["manual", "override"])).sum()) for d in set(es.driver)}
    drivers = sorted(out.rows["driver"].unique())
    assert drivers == [f"d{i:03d}" for i in range(6)] and out.failed == {} and out.skipped.empty
    assert sorted(out.computed) == drivers and out.reused == []
    for d, g in out.rows.groupby("driver"):                  # population once, personal and prior per size
        assert (g["variant"] == "population").sum() == 1
        for v in ("personal", "prior"):
            assert g.loc[g["variant"] == v, "size"].tolist() == ["5", "10", "all"]
        n_all = g.loc[(g["variant"] == "personal") & (g["size"] == "all"), "n_train"].iloc[0]
        assert g["n_test"].nunique() == 1 and g["n_test"].iloc[0] + n_all == n_events[d]     # every event once
        assert g["n_test"].iloc[0] == pytest.approx(0.3 * n_events[d], abs=2)
    keys = {f"test/{s}/{m}" for s in ("all", "override", "manual") for m in PROFILE_METRICS}
    runs = _runs()
    parent = runs[runs["tags.mlflow.parentRunId"].isna()].iloc[0]
    children = runs[runs["tags.mlflow.parentRunId"] == out.run_id]
    assert parent["run_id"] == out.run_id and len(children) == 6
    assert sorted(children["tags.driver"]) == drivers
    cols = set(children.columns)
    for k in keys:                                            # the training run's names, and the two others
        assert f"metrics.{k}" in cols and f"metrics.population/{k}" in cols and f"metrics.prior/{k}" in cols
        assert children[f"metrics.{k}"].notna().all()
    # the parent's means are the children's means
    np.testing.assert_allclose(parent["metrics.test/override/mse"], children["metrics.test/override/mse"].mean())
    np.testing.assert_allclose(parent["metrics.population/test/override/mse"],
                               children["metrics.population/test/override/mse"].mean())
    assert parent["tags.n_drivers"] == "6" and parent["tags.n_failed"] == "0"

    again = run_fleet(cfg)                                    # same config, data, code: nothing recomputed
    assert again.computed == [] and sorted(again.reused) == drivers
    pd.testing.assert_frame_equal(again.rows, out.rows)
    pd.testing.assert_frame_equal(again.curve, out.curve)


@pytest.mark.slow
def test_a_failing_driver_is_recorded_and_the_others_finish(cache, tmp_path, monkeypatch):
    import copacc.run.fleet as fleet
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "mlruns"))
    real = fleet.driver_task

    def flaky(item):
        if item["driver"] == "d002":
            raise RuntimeError("disk full while fitting d002")
        return real(item)

    monkeypatch.setattr(fleet, "driver_task", flaky)
    out = fleet.run_fleet(_cfg(cache, "model=ridge", "engine=serial", f"fleet.task_dir={tmp_path / 'tasks'}"))
    assert list(out.failed) == ["d002"] and "disk full while fitting d002" in out.failed["d002"]
    assert sorted(out.rows["driver"].unique()) == ["d000", "d001", "d003", "d004", "d005"]
    runs = _runs()
    parent = runs[runs["run_id"] == out.run_id].iloc[0]
    assert parent["tags.failed_drivers"] == "d002" and parent["tags.n_failed"] == "1"
    assert (runs["tags.mlflow.parentRunId"] == out.run_id).sum() == 5
    from copacc import tracking
    failures = pd.read_csv(tracking.download_artifact(out.run_id, "tables/failures.csv", tmp_path / "dl"))
    assert failures["driver"].tolist() == ["d002"] and "disk full" in failures["error"].iloc[0]

    monkeypatch.setattr(fleet, "driver_task", real)          # fixed: the rerun computes d002 only
    out2 = fleet.run_fleet(_cfg(cache, "model=ridge", "engine=serial", f"fleet.task_dir={tmp_path / 'tasks'}"))
    assert out2.computed == ["d002"] and len(out2.reused) == 5 and out2.failed == {}


def test_too_few_drivers_is_a_clear_error_before_any_simulation(cache, tmp_path, monkeypatch):
    from copacc.run.fleet import run_fleet
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "mlruns"))
    with pytest.raises(ValueError, match=r"fleet.max_drivers.*fleet.population_folds=3.*twin.n_drivers"):
        run_fleet(_cfg(cache, "model=ridge", "engine=serial", "fleet.max_drivers=2"))
    with pytest.raises(ValueError, match=r"'twin.n_drivers': 2, expected at least fleet.population_folds=3"):
        run_fleet(_cfg(cache, "model=ridge", "engine=serial", "twin.n_drivers=2"))
    with pytest.raises(ValueError, match="fleet.sizes"):
        run_fleet(_cfg(cache, "model=ridge", "engine=serial", "fleet.sizes=[10,5]"))
    assert not list(cache.glob("twin-*"))            # nothing was simulated


def _driver_results(task_dir: Path) -> int:
    return len(list(task_dir.glob("d0*.pkl"))) if task_dir.is_dir() else 0


@pytest.mark.slow
def test_a_crashed_job_on_the_dask_engine_recomputes_only_the_missing_drivers(cache, tmp_path, monkeypatch):
    """The job's whole process group (the app and its Dask workers) is killed once 2 drivers are
    done; the rerun reuses them, computes the rest, and gives the numbers of an uninterrupted run."""
    from copacc.run.fleet import run_fleet
    tasks = tmp_path / "tasks"
    env = {**os.environ, "COPACC_MLRUNS": str(tmp_path / "mlruns")}
    env.pop("MLFLOW_TRACKING_URI", None)
    args = [f"cache_dir={cache}", *FLEET, "model=mlp", f"fleet.task_dir={tasks}", "engine.n_workers=2",
            "hydra.run.dir=" + str(tmp_path / "out")]
    # the data set is simulated and the EventSet built before the crash test (the fixture's cache)
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "ref-mlruns"))
    ref = run_fleet(_cfg(cache, "model=mlp", "engine=serial", f"fleet.task_dir={tmp_path / 'ref-tasks'}"))
    p = subprocess.Popen([sys.executable, "-m", "copacc.cli.fleet", *args], cwd=ROOT, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.time() + 600
        while _driver_results(tasks) < 2 and p.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        done_before = _driver_results(tasks)
        assert p.poll() is None, "the job ended before it could be killed: " + p.stdout.read().decode()[-2000:]
        os.killpg(p.pid, signal.SIGKILL)                       # the app and its Dask workers
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert 2 <= done_before < 6
    done = _driver_results(tasks)
    r = subprocess.run([sys.executable, "-m", "copacc.cli.fleet", *args], cwd=ROOT, env=env, capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "mlruns"))
    runs = _runs()
    parent = runs[runs["tags.mlflow.parentRunId"].isna() & (runs["status"] == "FINISHED")].iloc[0]
    assert int(parent["tags.n_reused"]) == done and int(parent["tags.n_computed"]) == 6 - done
    assert parent["tags.engine"] == "dask" and parent["tags.n_failed"] == "0"
    from copacc import tracking
    rows = pd.read_csv(tracking.download_artifact(parent["run_id"], "tables/fleet_drivers.csv", tmp_path / "dl"),
                       dtype={"size": str}, keep_default_na=False, na_values=[""])
    want = ref.rows.sort_values(["driver", "variant", "size"]).reset_index(drop=True)
    got = rows.sort_values(["driver", "variant", "size"]).reset_index(drop=True)
    np.testing.assert_allclose(got["test/override/mse"].to_numpy(float), want["test/override/mse"].to_numpy(float),
                               rtol=1e-9)                     # the Dask run after the crash = the serial run


@pytest.mark.slow
def test_the_page_and_the_readme_block_are_written_from_the_run(cache, tmp_path, monkeypatch):
    """Every figure of docs/fleet.md and the README block is the run's: the curve's rows, the
    break-even, the comparison (recomputed here from the run's per-driver table), the run id."""
    from copacc.report.fleet import FLEET_COMMAND, ci, comparison_table, write_fleet_page
    from copacc.run.fleet import run_fleet
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp_path / "mlruns"))
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    docs, readme = tmp_path / "docs", tmp_path / "README.md"
    with pytest.raises(ValueError, match="no runs in MLflow experiment 'fleet'.*" + FLEET_COMMAND):
        write_fleet_page(docs, readme)
    readme.write_text("# x\n\n<!-- fleet:headline -->\n(generated by `make fleet`)\n<!-- /fleet:headline -->\n\nend\n")
    out = run_fleet(_cfg(cache, "model=ridge", "engine=serial", f"fleet.task_dir={tmp_path / 'tasks'}"))
    page = write_fleet_page(docs, readme).read_text()
    text = readme.read_text()
    assert "(generated by" not in text and text.endswith("<!-- /fleet:headline -->\n\nend\n")
    assert f"MLflow run `{out.run_id[:8]}`" in text and out.run_id in page
    for _, r in out.curve.iterrows():                         # the curve's rows, as the run computed them
        cell = ci(r["mean"], r["low"], r["high"], "{:.4f}")
        assert cell in page and cell in text, (r["variant"], r["size"])
    for v in ("personal", "prior"):                           # the break-even, or that there is none
        be = out.break_even[v]
        want = (f"the {v} model beats the population model from size **{be}**" if be is not None else
                f"the {v} model does not beat the population model")
        assert want in text and want in page
    comp = pd.read_csv(docs / "fleet" / "comparison.csv")
    again = comparison_table(out.rows, list(comp["metric"]), n_boot=200, seed=0)
    pd.testing.assert_frame_equal(comp.fillna(""), again.fillna(""), check_dtype=False)
    assert (docs / "fleet" / "learning_curve.png").stat().st_size > 0


#: what a fleet task loads: the population task and a driver task of the fleet's hybrid (ridge decoder) and
#: of the MLP, on synthetic data, in a fresh process
_TASKS = """
import json, sys
import numpy as np
from sklearn.ensemble import RandomForestClassifier
from copacc.run.fleet import driver_task, population_task
from copacc.zoo.decoders import RidgeDecoder
from copacc.zoo.clustering import AgglomerativeClusterer
from copacc.zoo.k_selection import FixedK
from copacc.zoo.mlp_profile import MlpProfile
from copacc.zoo.pipeline import HybridProfilePredictor
rng = np.random.default_rng(0)
X, A = rng.normal(size=(40, 11)), np.cumsum(rng.normal(size=(40, 20)), axis=1)
for model in (HybridProfilePredictor(AgglomerativeClusterer(), FixedK(2), RandomForestClassifier(10, random_state=0),
                                     RidgeDecoder()), MlpProfile(max_epochs=3, random_state=0)):
    m = population_task({"model": model, "X": X, "A": A, "W": None})
    driver_task({"driver": "d0", "A_te": A[:5], "dur_te": np.full(5, 10.0), "mode_te": np.array(["override"] * 5),
                 "sigma2": np.ones(20), "tau2": np.ones(20), "X_tr": X, "A_tr": A, "X_te": X[:5], "sizes": [10, 20],
                 "pop_te": m.predict(X[:5]), "pop_res_tr": A - m.predict(X), "model": model})
print(json.dumps(sorted(m.__file__ for k, m in sys.modules.items() if k.split(".")[0] == "copacc")))
"""


@pytest.mark.slow   # a subprocess
def test_the_task_key_covers_every_module_a_fleet_task_loads() -> None:
    """A fleet task's key digests FLEET_TASK_SOURCES only: every copacc module the tasks load must lie
    inside (one outside would let a changed model or metric reuse stale driver results)."""
    import json
    import subprocess
    import sys

    from copacc.data.provenance import PACKAGE_ROOT, source_files
    from copacc.run.fleet import FLEET_TASK_SOURCES
    r = subprocess.run([sys.executable, "-c", _TASKS], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr[-2000:]
    loaded = {Path(f).resolve() for f in json.loads(r.stdout.strip().splitlines()[-1])}
    covered = {p.resolve() for p in source_files(FLEET_TASK_SOURCES, PACKAGE_ROOT)}
    assert loaded and loaded <= covered, sorted(str(p.relative_to(PACKAGE_ROOT)) for p in loaded - covered)
    assert not any("data/twin" in str(p) or "/run/train" in str(p) for p in covered)   # the twin's edits reuse results
