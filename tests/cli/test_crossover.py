"""`python -m copacc.cli.crossover`: a small real sweep over the latent-intent level, read back from the
store into the page, the figure, the tables and the README block; the numbers equal the runs' own."""

from __future__ import annotations

import os
import subprocess

import pandas as pd
import pytest

from copacc.run.crossover import crossover_command
from tests.conftest import ROOT
from tests.helpers import DATA

pytestmark = pytest.mark.slow

HYB, REG = "ablation/no_decoder", "baseline/ridge"


@pytest.fixture(scope="module")
def crossover(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("crossover")
    env = {**os.environ, "COPACC_MLRUNS": str(tmp / "mlruns")}
    cmd = crossover_command(levels=(0.0, 0.6), seeds="0", configs=(HYB, REG),
                            extra=[f"cache_dir={tmp}/cache", f"hydra.sweep.dir={tmp}/sweep", *DATA,
                                   "protocol.n_folds=3"])
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env, timeout=1200)
    assert r.returncode == 0, r.stderr[-3000:]
    readme = tmp / "README.md"
    readme.write_text("intro\n<!-- crossover:headline -->\nold\n<!-- /crossover:headline -->\nend\n")
    return tmp, readme


def test_the_page_is_written_from_the_store_and_equals_the_runs(crossover, monkeypatch) -> None:
    tmp, readme = crossover
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp / "mlruns"))
    from copacc import tracking
    from copacc.report.crossover import write_crossover
    page = write_crossover(tmp / "docs", readme, hybrids=(HYB,), regressors=(REG,))
    text = page.read_text()
    assert "![crossover](crossover/crossover.png)" in text and "4 jobs, 0 not finished" in text
    assert (tmp / "docs" / "crossover" / "crossover.png").is_file()
    assert (tmp / "docs" / "crossover" / "crossover.svg").is_file()
    est = pd.read_csv(tmp / "docs" / "crossover" / "estimates.csv")
    assert sorted(zip(est["level"], est["config"])) == [(0.0, HYB), (0.0, REG), (0.6, HYB), (0.6, REG)]
    # one data set, one repeat: the page's override MSE is the run's own test/override/mse
    runs = tracking.runs_frame("crossover")
    kids = runs[runs["tags.mlflow.parentRunId"].notna()]
    for _, r in kids.iterrows():
        lev = 0.6 if "intent_latent_sd=0.6" in r["tags.job_overrides"] else 0.0
        cfg = r["tags.config_label"].split(" · ")[0]
        row = est[(est["level"] == lev) & (est["config"] == cfg)].iloc[0]
        assert row["mse"] == pytest.approx(r["metrics.test/override/mse"], rel=1e-9)
        assert row["n_events"] == r["metrics.test/override/n_events"]
    cmp = pd.read_csv(tmp / "docs" / "crossover" / "comparisons.csv")
    assert len(cmp) == 2 * 3 and set(cmp["hybrid"]) == {HYB} and set(cmp["regressor"]) == {REG}
    body = readme.read_text()
    assert body.startswith("intro\n<!-- crossover:headline -->\n![crossover](docs/crossover/crossover.png)")
    assert "old" not in body and body.endswith("<!-- /crossover:headline -->\nend\n")
    parent = runs[runs["tags.mlflow.parentRunId"].isna()].iloc[0]["run_id"]
    assert "crossover/estimates.csv" in tracking.list_artifacts(parent, "crossover")


def test_a_repair_sweep_replaces_the_jobs_it_re_ran(crossover, monkeypatch) -> None:
    """The page can be written from a sweep and a later one that re-ran some of its jobs: each job counts
    once, with its newest finished run; a sweep without failures has nothing to repair."""
    tmp, _ = crossover
    monkeypatch.setenv("COPACC_MLRUNS", str(tmp / "mlruns"))
    from copacc import tracking
    from copacc.run.crossover import collect, repair_commands
    from copacc.run.leaderboard import select_runs
    first = select_runs("crossover", "latest").parent_run_id
    assert repair_commands(parent=first) == []
    env = {**os.environ, "COPACC_MLRUNS": str(tmp / "mlruns")}
    cmd = crossover_command(levels=(0.6,), seeds="0", configs=(REG,),
                            extra=[f"cache_dir={tmp}/cache", f"hydra.sweep.dir={tmp}/sweep2", *DATA,
                                   "protocol.n_folds=3", "reuse=false"])
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    second = select_runs("crossover", "latest").parent_run_id
    assert second != first
    both = collect(parents=[first, second])
    assert both.n_jobs == 4 and both.parent_run_ids == [first, second] and both.not_finished.empty
    assert len(both.events.groupby(["level", "config"])) == 4
    newer = tracking.runs_frame("crossover").query("`tags.mlflow.parentRunId` == @second").iloc[0]
    row = both.events[(both.events["level"] == 0.6) & (both.events["config"] == REG)]
    assert set(row["run_id"]) == {newer["run_id"]}                               # the re-run, not the first
    assert row["mse"].mean() == pytest.approx(newer["metrics.test/override/mse"], rel=1e-9)
