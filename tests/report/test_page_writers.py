"""The four page writers (fleet, calibration, results, personalisation) on hand-made runs: the pages, CSVs,
copied figures and README blocks they write, with known numbers.

The MLflow store is replaced by a fake (``tracking.runs_frame`` / ``download_artifact`` /
``leaderboard.select_runs`` read hand-made tables) and the leaderboard's figures by a stub, so nothing
here trains, simulates or opens a database. Per-event values are constant per configuration, so every
bootstrap interval is degenerate and every cell is known exactly.
"""

from __future__ import annotations

import datetime
import logging
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from copacc.evaluate.metrics import PROFILE_METRICS
from copacc.evaluate.scoring import RELIABILITY_LEVELS, coverage_name
from copacc.report import calibration as rcal
from copacc.report import fleet as rfleet
from copacc.report import personalise as rpers
from copacc.report import results as rres
from copacc.report.blocks import headline_markers

TODAY = datetime.date(2024, 5, 6)


class FakeStore:
    """Runs and artifacts of a fake MLflow store, served through the functions the writers call."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.runs: dict[str, pd.DataFrame] = {}
        self.selections: dict[str, object] = {}

    def put(self, run_id: str, path: str, content: pd.DataFrame | bytes) -> None:
        p = self.root / run_id / path
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            p.write_bytes(content)
        else:
            content.to_csv(p, index=False)

    def download_artifact(self, run_id: str, path: str, dst: Path) -> Path:
        src = self.root / run_id / path
        if not src.is_file():
            raise FileNotFoundError(f"run {run_id} has no artifact {path!r}")
        Path(dst).mkdir(parents=True, exist_ok=True)
        return Path(shutil.copy(src, Path(dst) / src.name))

    def runs_frame(self, experiment: str, parent_run_id: str | None = None) -> pd.DataFrame:
        return self.runs.get(experiment, pd.DataFrame()).copy()


@pytest.fixture
def store(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> FakeStore:
    from copacc import tracking
    from copacc.run import identity
    from copacc.run import leaderboard as lb
    s = FakeStore(tmp_path / "store")
    monkeypatch.setattr(tracking, "download_artifact", s.download_artifact)
    monkeypatch.setattr(tracking, "runs_frame", s.runs_frame)
    monkeypatch.setattr(tracking, "store_label", lambda: "/fake/store")
    monkeypatch.setattr(lb, "select_runs", lambda experiment, parent="latest", run_ids=None: s.selections[experiment])
    monkeypatch.setattr(identity, "code_digest", lambda: "c0dedigest")
    for mod in (rcal, rres, rpers):
        monkeypatch.setattr(mod, "_dt", SimpleNamespace(date=SimpleNamespace(today=lambda: TODAY)))
    return s


def _readme(path: Path, name: str, markers: bool = True) -> Path:
    start, end = headline_markers(name)
    path.write_text(f"# top\n\n{start}\nold block\n{end}\n\ntail\n" if markers else "# no markers here\n")
    return path


def _block(readme: Path, name: str) -> str:
    start, end = headline_markers(name)
    text = readme.read_text()
    assert text.startswith("# top\n\n") and text.endswith(f"{end}\n\ntail\n") and "old block" not in text
    return text[text.index(start) + len(start): text.index(end)]


# -- fleet -----------------------------------------------------------------------------------------------
def _fleet_run(store: FakeStore, rid: str, *, be_personal: str, be_prior: str, failures: bool, hybrid: bool,
               **tags: object) -> None:
    """A fleet parent run of six drivers: its learning curve, per-driver table, figures, params and tags."""
    curve = pd.DataFrame([
        # variant, size, n_train, mean, low, high, diff, diff_low, diff_high, p_value
        ("personal", "5", 5, 0.35, 0.31, 0.40, 0.01, -0.02, 0.03, np.nan),
        ("personal", "10", 10, 0.30, 0.27, 0.34, -0.04, -0.06, -0.01, 0.031),
        ("personal", "all", 23.5, 0.28, 0.25, 0.31, -0.06, -0.08, -0.03, 0.004),
        ("population", "5", 5, 0.34, 0.30, 0.38, np.nan, np.nan, np.nan, np.nan),
        ("population", "all", 23.5, 0.34, 0.30, 0.38, np.nan, np.nan, np.nan, np.nan),
        ("prior", "all", 23.5, 0.33, 0.29, 0.37, -0.01, -0.03, 0.02, 0.5),
    ], columns=["variant", "size", "n_train", "mean", "low", "high", "diff", "diff_low", "diff_high", "p_value"])
    curve.insert(3, "n_drivers", 6)
    value = {"personal": 0.4, "population": 0.5, "prior": 0.45}
    rows = []
    for d in range(6):
        for v, sizes in (("personal", ["5", "all"]), ("population", ["all"]), ("prior", ["all"])):
            for s in sizes:
                err = "ValueError: too few events" if failures and v == "personal" and s == "5" and d < 2 else ""
                rows.append({"driver": f"d{d}", "variant": v, "size": s, "error": err,
                             **{f"test/{sub}/{m}": np.nan if err else value[v]
                                for sub in ("override", "all") for m in PROFILE_METRICS}})
    store.put(rid, "tables/learning_curve.csv", curve)
    store.put(rid, "tables/fleet_drivers.csv", pd.DataFrame(rows))
    store.put(rid, "figures/learning_curve.png", b"png of " + rid.encode())
    store.put(rid, "figures/learning_curve.svg", b"svg of " + rid.encode())
    run = {"run_id": rid, "status": "FINISHED", "start_time": pd.Timestamp("2024-01-02"),
           "tags.mlflow.parentRunId": None, "params.fleet.metric": "test/override/mse", "params.seed": "3",
           "params.fleet.n_boot": "50", "params.fleet.test_size": "0.3", "params.fleet.population_folds": "5",
           "params.engine.n_workers": "2", "tags.config_label": "paper", "tags.n_drivers": "6",
           "tags.break_even_personal": be_personal, "tags.break_even_prior": be_prior, "tags.command": "",
           "tags.n_computed": "4", "tags.n_reused": "2", "tags.n_failed": "0", "tags.failed_drivers": "",
           "tags.n_skipped": "0", "tags.engine": "serial", "tags.dataset_fingerprint": "f" * 40,
           "tags.git_commit": "abcdef1234567890", "metrics.time/fleet_s": 123.4, "metrics.time/data_s": 45.6,
           **{f"params.model.{slot}.class": f"copacc.zoo.{slot}.{slot.title()}X" if hybrid else np.nan
              for slot in ("clusterer", "k_selection", "classifier", "decoder")},
           **{f"tags.{k}": v for k, v in tags.items()}}
    child = {"run_id": "child", "status": "FINISHED", "start_time": pd.Timestamp("2024-03-01"),
             "tags.mlflow.parentRunId": rid}
    store.runs["fleet"] = pd.concat([store.runs.get("fleet", pd.DataFrame()), pd.DataFrame([run, child])],
                                    ignore_index=True)


def test_the_fleet_page_and_readme_block_have_the_run_s_curve_break_even_and_comparison(store, tmp_path) -> None:
    _fleet_run(store, "run1aaaabbbbcccc", be_personal="10", be_prior="None", failures=True, hybrid=True,
               command="python -m copacc.cli.fleet experiment=fleet fleet.n=6", n_failed="1", failed_drivers="d7")
    docs, readme = tmp_path / "docs", _readme(tmp_path / "README.md", "fleet")
    (docs / "fleet").mkdir(parents=True)
    (docs / "fleet" / "stale.txt").write_text("from an earlier run")
    out = rfleet.write_fleet_page(docs, readme)
    assert out == docs / "fleet.md"
    page, block = out.read_text(), _block(readme, "fleet")
    assert sorted(p.name for p in (docs / "fleet").iterdir()) == ["comparison.csv", "learning_curve.csv",
                                                                  "learning_curve.png", "learning_curve.svg"]
    assert (docs / "fleet" / "learning_curve.png").read_bytes() == b"png of run1aaaabbbbcccc"
    curve_rows = ["| personal | 5 | 5 | 6 | 0.3500 [0.3100, 0.4000] | +0.0100 [-0.0200, +0.0300] |  |",
                  "| personal | 10 | 10 | 6 | 0.3000 [0.2700, 0.3400] | -0.0400 [-0.0600, -0.0100] | 0.031 |",
                  "| personal | all | 24 | 6 | 0.2800 [0.2500, 0.3100] | -0.0600 [-0.0800, -0.0300] | 0.004 |",
                  "| population | any | – | 6 | 0.3400 [0.3000, 0.3800] |  |  |",      # one row, whatever n
                  "| prior | all | 24 | 6 | 0.3300 [0.2900, 0.3700] | -0.0100 [-0.0300, +0.0200] | 0.5 |"]
    table = "\n".join(["| variant | size | median n | drivers | mean [95 % CI] | Δ vs population [95 % CI] | "
                       "p (Wilcoxon) |", "|---|---|---|---|---|---|---|", *curve_rows])
    assert table in page and table in block
    headline = ("On the twin's fleet of 6 drivers (paper: ClustererX, K_SelectionX, ClassifierX, DecoderX, seed 3), "
                "scored by `test/override/mse` on each driver's held-out events: the personal model beats the "
                "population model from size **10** (median 10 training events); the prior model does not beat the "
                "population model (with its whole interval) at any size, up to all of the driver's training events "
                "(median 24; with all of them, Δ = -0.0100 [-0.0300, +0.0200]). Over all held-out events "
                "(`test/all/mse`, manual drives too): personal − population -0.1 [-0.1, -0.1], prior − population "
                "-0.05 [-0.05, -0.05]. Measured by `python -m copacc.cli.fleet experiment=fleet fleet.n=6` (then "
                "`python -m copacc.cli.fleet_page`); MLflow run `run1aaaa`, 123 s on this 2-core machine.")
    assert block.startswith("\n" + headline + " Details: [docs/fleet.md](docs/fleet.md).\n\n| variant |")
    assert f"\n{headline}\n" in page and "Details:" not in page           # the page links nothing to itself
    assert ("| test/override/mse | 0.4 [0.4, 0.4] | 0.5 [0.5, 0.5] | 0.45 [0.45, 0.45] | -0.1 [-0.1, -0.1] | "
            "-0.05 [-0.05, -0.05] |") in page
    assert ("Personal fits that could not be made (counted as missing at that size, not as errors of the model): "
            "size 5: 2 driver(s) (ValueError).") in page
    assert "  1 failed: d7, 0 skipped);" in page and "of which 46 s to get the data set" in page
    assert "from MLflow run run1aaaabbbbcccc; do not edit" in page and "(50 resamples)" in page
    comp = pd.read_csv(docs / "fleet" / "comparison.csv")
    assert list(comp["metric"]) == [f"test/{s}/{m}" for s in ("override", "all") for m in PROFILE_METRICS]
    assert comp.loc[0, "personal − population"] == "-0.1 [-0.1, -0.1]"
    pd.testing.assert_frame_equal(pd.read_csv(docs / "fleet" / "learning_curve.csv", dtype={"size": str}),
                                  pd.read_csv(store.root / "run1aaaabbbbcccc" / "tables" / "learning_curve.csv",
                                              dtype={"size": str}))


def test_the_fleet_page_without_a_break_even_failures_or_readme_block(store, tmp_path, caplog) -> None:
    _fleet_run(store, "run2", be_personal="", be_prior="all", failures=False, hybrid=False)
    _fleet_run(store, "run3", be_personal="5", be_prior="5", failures=False, hybrid=False)   # not the one asked for
    readme = _readme(tmp_path / "README.md", "fleet", markers=False)
    with caplog.at_level(logging.WARNING, logger="copacc.fleet"):
        page = rfleet.write_fleet_page(tmp_path / "docs", readme, run_id="run2").read_text()
    assert readme.read_text() == "# no markers here\n" and "has no <!-- fleet:headline --> block" in caplog.text
    assert ("(paper, seed 3), scored by `test/override/mse` on each driver's held-out events: the personal model "
            "does not beat the population model (with its whole interval) at any size, up to all of the driver's "
            "training events (median 24; with all of them, Δ = -0.0600 [-0.0800, -0.0300]); the prior model beats "
            "the population model from size **all** (median 24 training events).") in page
    assert "Personal fits that could not be made" not in page and "0 failed, 0 skipped);" in page
    assert f"Measured by `{rfleet.FLEET_COMMAND}`" in page and f"Reproduce: `{rfleet.FLEET_COMMAND}`" in page


def test_the_fleet_page_names_the_command_when_the_store_has_no_run(store, tmp_path) -> None:
    with pytest.raises(ValueError, match=r"no runs in MLflow experiment 'fleet' \(store /fake/store\)"):
        rfleet.write_fleet_page(tmp_path / "docs", None)
    store.runs["fleet"] = pd.DataFrame([{"run_id": "r", "status": "RUNNING", "start_time": pd.Timestamp(0),
                                         "tags.mlflow.parentRunId": None}])
    with pytest.raises(ValueError, match="no FINISHED fleet run"):
        rfleet.write_fleet_page(tmp_path / "docs", None)
    assert not (tmp_path / "docs").exists()


# -- calibration -----------------------------------------------------------------------------------------
def _selection(store: FakeStore, experiment: str, configs: list[tuple[str, pd.DataFrame]], *,
               parent_seconds: float | None, not_finished: bool, **metrics: list[float]):
    """A sweep of ``configs`` (label, per-event predictions), each one finished run, and its parent run."""
    from copacc.run.leaderboard import Selection
    fin = []
    for i, (label, pred) in enumerate(configs):
        rid = f"{experiment}-run{i}"
        store.put(rid, "tables/predictions.csv", pred)
        fin.append({"run_id": rid, "config_id": f"cfg{i}", "label": label, "stratum": "s0", "status": "FINISHED",
                    "params.protocol.n_folds": "5", "params.protocol.n_repeats": "3",
                    **{f"metrics.{k}": v[i] for k, v in metrics.items()}})
    nf = pd.DataFrame({"run_id": ["nf"], "label": ["baseline/mlp"], "status": ["FAILED"], "error": ["boom"]})
    start = pd.Timestamp("2024-01-01 10:00")
    parent = [] if parent_seconds is None else [{"run_id": f"{experiment}-parent", "start_time": start,
                                                 "end_time": start + pd.Timedelta(seconds=parent_seconds)}]
    store.runs[experiment] = pd.DataFrame(parent, columns=["run_id", "start_time", "end_time"])
    store.selections[experiment] = Selection(pd.DataFrame(fin), nf if not_finished else nf.iloc[:0],
                                             f"{experiment}-parent", [])


def _events(n: int = 8, **columns: float) -> pd.DataFrame:
    """``n`` test events (half of them overrides), every column constant."""
    return pd.DataFrame({"repeat": 0, "trip": "t1", "event": np.arange(n),
                         "mode": np.where(np.arange(n) % 2 == 0, "override", "manual"), **columns})


def _dist(crps: float, bias: float) -> dict[str, float]:
    return {"mse": 0.3, "crps": crps, "width90": 1.0, "energy": crps + 0.1,
            **{coverage_name(q): min(q + bias, 1.0) for q in RELIABILITY_LEVELS}}


def test_the_calibration_page_has_the_board_reliability_verdict_and_timing(store, tmp_path) -> None:
    _selection(store, "cal", [("paper · protocol=cv", _events(**_dist(0.2, -0.01))),
                              ("baseline/gpr · protocol=cv", _events(**_dist(0.3, 0.05))),
                              ("baseline/ridge · protocol=cv", _events(mse=0.4))],
               parent_seconds=450.0, not_finished=True,
               **{"time/fit_predict_s": [10.0, 11.0, 12.0], "time/predict_dist_s": [2.5, 3.0, np.nan]})
    docs, readme = tmp_path / "docs", _readme(tmp_path / "README.md", "calibration")
    out = rcal.write_calibration(docs, readme, "cal", command_s=42.4)
    page, block = out.read_text(), _block(readme, "calibration")
    assert sorted(p.name for p in (docs / "calibration").iterdir()) == ["board.csv", "reliability.csv",
                                                                        "reliability.png", "reliability.svg"]
    assert ("Generated by `python -m copacc.cli.calibration` on 2024-05-06 from the MLflow store (experiment `cal`, "
            "sweep `cal-parent`, code digest `c0dedigest`).") in page
    assert "repeated stratified 5-fold cross-validation × 3 repeats" in page and "(1 data set(s))" in page
    verdict = ("**Best calibrated: paper** — calibration error 0.010 (mean |coverage − level| over the levels 0.5, "
               "0.6, 0.7, 0.8, 0.9, 0.95; its 90 % intervals cover 0.890); the least calibrated is baseline/gpr "
               "(0.050). **Lowest CRPS: paper** (0.2000 m/s²).")
    assert f"\n{verdict}\n" in page and f"\n{verdict}\n" in block
    assert ("| paper | 0.490 [0.490, 0.490] | 0.590 [0.590, 0.590] | 0.690 [0.690, 0.690] | 0.790 [0.790, 0.790] | "
            "0.890 [0.890, 0.890] | 0.940 [0.940, 0.940] | 0.010 |") in page
    assert "| baseline/ridge | – | – | – | – | – | – | – |" in page              # no predictive distribution
    assert "- not finished: baseline/mlp (FAILED) boom" in page
    assert ("3 finished configuration(s) × 5 folds × 3 repeats (plus one refit each) on this 2-core machine, joblib "
            "launcher with 2 processes: **450 s** wall time for the sweep (parent run, start to end), 42 s for the "
            "sweep command.") in page
    assert "| paper | 10.0 | 2.5 |\n| baseline/gpr | 11.0 | 3.0 |\n| baseline/ridge | 12.0 |  |" in page
    assert ("| paper | 0.2000 [0.2000, 0.2000] | 0.890 [0.890, 0.890] | 1.000 [1.000, 1.000] | 0.010 |\n"
            "| baseline/gpr | 0.3000 [0.3000, 0.3000] | 0.950 [0.950, 0.950] | 1.000 [1.000, 1.000] | 0.050 |\n"
            "| baseline/ridge | – | – | – | – |") in block
    assert "![reliability](docs/calibration/reliability.png)" in block and "](calibration/reliability.png)" in page
    board = pd.read_csv(docs / "calibration" / "board.csv")
    assert list(board["label"]) == ["paper", "baseline/gpr", "baseline/ridge"]
    assert board["calibration_error"].round(6).tolist()[:2] == [0.01, 0.05] and np.isnan(board["calibration_error"][2])
    rel = pd.read_csv(docs / "calibration" / "reliability.csv")
    assert len(rel) == 3 * len(RELIABILITY_LEVELS) and list(rel.columns) == ["label", "level", "coverage", "low",
                                                                             "high"]


def test_the_calibration_page_without_parent_run_or_readme_and_with_an_empty_sweep(store, tmp_path,
                                                                                    monkeypatch) -> None:
    monkeypatch.setattr(rcal, "plot_reliability", lambda rel, table, path: path)     # the figure: the test above
    _selection(store, "cal2", [("baseline/gpr", _events(**_dist(0.3, 0.02))), ("baseline/gmr", _events(**_dist(0.25, 0.08)))],
               parent_seconds=None, not_finished=False)
    page = rcal.write_calibration(tmp_path / "docs", None, "cal2").read_text()
    assert ("**Best calibrated: baseline/gpr** — calibration error 0.020 (mean |coverage − level| over the levels "
            "0.5, 0.6, 0.7, 0.8, 0.9, 0.95; its 90 % intervals cover 0.920); the least calibrated is baseline/gmr "
            "(0.075). **Lowest CRPS: baseline/gmr** (0.2500 m/s²); baseline/gpr's CRPS is 0.3000 (rank 2).") in page
    assert "**nan s** wall time for the sweep (parent run, start to end). Per run" in page     # no parent, no command
    assert "not finished" not in page and "| baseline/gpr |  |  |" in page                    # no time/ metrics
    from copacc.run.leaderboard import Selection
    store.selections["empty"] = Selection(pd.DataFrame(columns=["run_id", "label"]), pd.DataFrame(), "p", [])
    with pytest.raises(ValueError, match="no FINISHED run in the newest sweep of 'empty'"):
        rcal.write_calibration(tmp_path / "docs2", None, "empty")


# -- results ---------------------------------------------------------------------------------------------
def _stub_write_board(calls: list):
    """What replaces the leaderboard's writer: a Markdown file and one fake figure per interval metric."""
    from copacc.run import leaderboard as lb

    def write_board(board, sel, out, title="copacc leaderboard"):
        calls.append((title, Path(out)))
        (Path(out) / "figures").mkdir(parents=True, exist_ok=True)
        (Path(out) / "leaderboard.md").write_text(lb.to_markdown(board))
        figs = [Path(out) / "figures" / f"intervals_{lb.slug(m)}.png" for m in board.metrics[:2]]
        for f in figs:
            f.write_bytes(b"png")
        return [Path(out) / "leaderboard.md", *figs]
    return write_board


def _jobs(store: FakeStore, experiment: str, statuses: list[str]) -> None:
    sel = store.selections[experiment]
    jobs = pd.DataFrame({"job_num": range(len(statuses), 0, -1), "label": sel.finished["label"],
                         "status": statuses, "seconds": [30.0 + 10 * i for i in range(len(statuses))],
                         "run_id": sel.finished["run_id"], "overrides": "model=x", "error": ""})
    store.put(f"{experiment}-parent", "tables/jobs.csv", jobs)


def _res_events(shift: float) -> pd.DataFrame:
    return _events(12, mse=0.3 + shift, peak_accel_err=0.2 + shift, corr=0.8 - shift, dtw=1.5 + shift)


def test_the_results_page_has_the_board_the_paper_s_wins_and_losses_figures_and_speed(store, tmp_path,
                                                                                      monkeypatch) -> None:
    from copacc.run import leaderboard as lb
    calls: list = []
    monkeypatch.setattr(lb, "write_board", _stub_write_board(calls))
    times = {"time/data_s": [12.0, 12.0], "time/fit_predict_s": [20.0, 21.0], "time/refit_s": [3.0, 3.0],
             "time/logging_s": [1.2, np.nan]}
    _selection(store, "res", [("paper · protocol=cv", _res_events(0.0)), ("baseline/gpr · protocol=cv",
                                                                          _res_events(0.2))],
               parent_seconds=665.0, not_finished=True, **times,
               **{m: [0.3, 0.5] for m in rres.HEADLINE_METRICS})
    _jobs(store, "res", ["FINISHED", "REUSED"])
    docs, readme = tmp_path / "docs", _readme(tmp_path / "README.md", "results")
    (docs / "results" / "old").mkdir(parents=True)
    out = rres.write_results(docs, readme, "res")
    page, block = out.read_text(), _block(readme, "results")
    assert calls == [("copacc results (res)", docs / "results")] and not (docs / "results" / "old").exists()
    assert sorted(p.name for p in (docs / "results").iterdir()) == ["figures", "jobs.csv", "leaderboard.md"]
    assert list(pd.read_csv(docs / "results" / "jobs.csv").columns) == ["job_num", "label", "status", "seconds",
                                                                         "run_id"]
    assert "on 2024-05-06 from the MLflow store (experiment `res`, sweep `res-parent`, code digest `c0dedigest`; " \
           "numpy " in page
    assert "| paper | 1 | 0.3 [0.3, 0.3] (1) | 0.2 [0.2, 0.2] (1) | 0.8 [0.8, 0.8] (1) |" in page
    summary = ("- **test/override/mse**: paper 0.3 [0.3, 0.3], rank 1 of 2 — significantly better than baseline/gpr "
               "(+0.2, p = ")
    assert summary in page and summary in block
    assert "- test/override/mse: **baseline/gpr** vs paper: Δ = +0.2 [+0.2, +0.2], Holm-corrected p = " in page
    assert "→ paper is better" in page and "- note: common to every configuration: protocol=cv" in page
    assert "- not finished: baseline/mlp (FAILED) boom" in page
    assert ("![intervals_test_override_mse](results/figures/intervals_test_override_mse.png)\n"
            "![intervals_test_override_peak_accel_err](results/figures/intervals_test_override_peak_accel_err.png)"
            ) in page
    assert ("2 configurations (2 finished) × 5 folds × 3 repeats (plus one refit each) on this 2-core machine, "
            "joblib launcher with 2 processes: **665 s** wall time for the sweep, the twin simulated in the sweep "
            "(cold cache); the five slowest jobs (baseline/gpr, paper) take 100% of the 70 job-seconds, and fitting "
            "and predicting the splits 59% of all of them (with reused runs the sweep trains only what is new).") in page
    assert "| baseline/gpr | REUSED | 40 |  |  |  |  |\n| paper | FINISHED | 30 | 12.0 | 20.0 | 3.0 | 1.2 |" in page
    assert block.startswith("\n| configuration | runs | test/override/mse (lower is better) | "
                            "test/override/peak_accel_err (lower is better) | test/override/corr (higher is better) | "
                            "Δ test/override/mse vs paper |")
    assert block.endswith("\n\n(protocol cv, default twin; generated by `make results`, details in "
                          "[docs/results.md](docs/results.md))\n")


def test_without_the_paper_pipeline_the_results_compare_with_the_best_and_say_so(store, tmp_path,
                                                                                 monkeypatch) -> None:
    from copacc.run import leaderboard as lb
    monkeypatch.setattr(lb, "write_board", _stub_write_board([]))
    _selection(store, "res2", [("baseline/ridge", _res_events(0.1)), ("baseline/gpr", _res_events(0.0))],
               parent_seconds=60.0, not_finished=False, **{"time/data_s": [1.0, 1.0]},
               **{m: [0.3, 0.5] for m in rres.HEADLINE_METRICS})
    _jobs(store, "res2", ["FINISHED", "FINISHED"])
    page = rres.write_results(tmp_path / "docs", None, "res2").read_text()
    assert ("- note: the paper pipeline has no finished run (reference 'paper' is not among the configurations: "
            "baseline/ridge, baseline/gpr); Δ is against baseline/gpr") in page
    assert "**60 s** wall time for the sweep, the data from the cache;" in page and "reused runs" not in page
    with pytest.raises(ValueError, match="unknown metric"):            # not about the reference: not caught
        rres.write_results(tmp_path / "docs", None, "res2", metrics=("test/override/nope",))


# -- personalisation -------------------------------------------------------------------------------------
def _seed_result(tmp_path: Path, seed: int, controllers: list[str], ratio: float, onset: bool) -> dict:
    """One seed's validation and closed loop, every metric a known constant."""
    from copacc.data.profiles import DESCRIPTOR_NAMES
    label = controllers[1]
    V = {"validate/rule/n_forced": 40.0 + seed, "validate/rule/n_selected": 12.0,
         "validate/rule/truth_precision": 0.8, "validate/rule/truth_recall": 0.6}
    for g in ("baseline", "override", "predicted"):
        for q in DESCRIPTOR_NAMES:
            V[f"validate/{g}/{q}"] = 1.0 + seed
            V |= {f"validate/{g}/wasserstein_{q}": 0.5, f"validate/{g}/ks_{q}": 0.25} if g != "override" else {}
    for name in ("acc", label):
        V |= {f"validate/truth/{name}/{k}": 1.5 for k in ("mae", "dtw", "peak_accel_err", "velocity_gained_err")}
    V |= {f"validate/truth/{label}/mae_ratio_to_acc": ratio, f"validate/truth/{label}/mae_ratio_to_acc_lo": ratio - 0.1,
          f"validate/truth/{label}/mae_ratio_to_acc_hi": ratio + 0.1}
    if onset:
        V |= {f"validate/truth/onset/{k}_at_{t}": 1.0 for k in ("executed", "desired") for t in ("2s", "0.5s")}
    C = {}
    for i, c in enumerate(controllers):
        p = f"closed_loop/{c}/"
        rate = 0.5 - 0.1 * i + 0.02 * seed
        C |= {p + "override_rate": rate, p + "override_rate_lo": rate - 0.05, p + "override_rate_hi": rate + 0.05,
              **({} if c == "generic" else {p + "override_rate_reduction": 0.1 * i}), p + "pass_time_s": 6.0, p + "max_jerk_mps3": 2.0 + i,
              p + "min_time_headway_s": 1.0, p + "min_ttc_s": 4.0, p + "collisions": 0.0, p + "limit_violations": 1.0,
              p + "references_clipped": 2.0, p + "references_refused": 0.0, p + "presses_while_following": 0.5}
    run_dir = tmp_path / f"run{seed}"
    (run_dir / "figures").mkdir(parents=True)
    for name in ("validate_distributions.png", "closed_loop.png", "closed_loop.svg"):
        (run_dir / "figures" / name).write_bytes(f"seed {seed} {name}".encode())
    return {"seed": seed, "run_dir": str(run_dir),
            "validate": SimpleNamespace(metrics=V, rule="speed > 20 m/s", seconds=12.3),
            "closed_loop": SimpleNamespace(metrics=C, controllers=controllers, seconds=45.6)}


def test_the_personalisation_page_and_readme_block_have_every_seed_s_numbers(store, tmp_path) -> None:
    ctl = ["generic", "paper", "oracle", "generic_assist", "paper_assist", "oracle_assist"]
    results = [_seed_result(tmp_path, s, ctl, r, onset=True) for s, r in ((0, 0.8), (1, 0.9))]
    docs, readme = tmp_path / "docs", _readme(tmp_path / "README.md", "personalise")
    page = rpers.write_report(results, docs, readme).read_text()
    block = _block(readme, "personalise")
    assert sorted(p.name for p in (docs / "personalisation").iterdir()) == ["closed_loop.png", "closed_loop.svg",
                                                                            "validate_distributions.png"]
    assert (docs / "personalisation" / "closed_loop.png").read_bytes() == b"seed 0 closed_loop.png"   # the first seed's
    assert page.startswith("# Does it personalise? Validation on forced-ACC contexts and the closed loop\n\n"
                           "Generated by `make personalise` on 2024-05-06 (twin seeds 0, 1; MLflow experiment ")
    assert "Rule (seed 0): speed > 20 m/s.\n" in page and "| 0 | 40 | 12 | 0.80 | 0.60 |\n| 1 | 41 | 12 | 0.80 | 0.60 |" in page
    assert "| override | 1.5 [1, 2] | 1.5 [1, 2] | 1.5 [1, 2] |  |  |  |  |  |  |" in page
    assert "| baseline | 1.5 [1, 2] | 1.5 [1, 2] | 1.5 [1, 2] | 0.5 [0.5, 0.5] |" in page
    assert "| acc | 1.5 [1.5, 1.5] | 1.5 [1.5, 1.5] | 1.5 [1.5, 1.5] | 1.5 [1.5, 1.5] | 1 |  |" in page
    assert ("| paper (model) | 1.5 [1.5, 1.5] | 1.5 [1.5, 1.5] | 1.5 [1.5, 1.5] | 1.5 [1.5, 1.5] | 0.85 [0.80, 0.90] | "
            "0.80 [0.70, 0.90]; 0.90 [0.80, 1.00] |") in page
    assert "| | 0.5s | 2s |\n|---|---|---|\n| executed | 1.00 [1.00, 1.00] | 1.00 [1.00, 1.00] |" in page
    assert "| generic | 0.51 [0.50, 0.52] |  | 6.0 [6.0, 6.0] | 2.00 [2.00, 2.00] |" in page     # no reduction
    assert ("| paper | 0.41 [0.40, 0.42] | 0.10 [0.10, 0.10] | 6.0 [6.0, 6.0] | 3.00 [3.00, 3.00] | 1.00 [1.00, 1.00] | "
            "4.0 [4.0, 4.0] | 0 | 2 | 4 / 0 | 0.50 [0.50, 0.50] |") in page
    assert "| controller | seed 0 | seed 1 |\n|---|---|---|\n| generic | 0.50 [0.45, 0.55] | 0.52 [0.47, 0.57] |" in page
    assert page.endswith("Time per seed (s): seed 0: validation 12, closed loop 46; seed 1: validation 12, closed loop 46\n\n")
    assert ("- On the forced-ACC events in potential-override contexts, the paper's profiles are **closer to** the "
            "driver's desired profiles than the ACC's own: MAE ratio model / ACC = 0.85 [0.80, 0.90].") in block
    assert ("paper vs generic ACC: override rate lower (-0.10 [-0.10, -0.10] in override rate); the oracle (the "
            "driver's own desired profile) vs generic: lower (-0.20 [-0.20, -0.20] in override rate).") in block
    assert "With the overtaking assist: paper_assist vs the assist alone (generic_assist): lower" in block
    assert "| oracle_assist | 0.01 [0.00, 0.02] | 6.0 [6.0, 6.0] | 7.00 [7.00, 7.00] | 1.00 [1.00, 1.00] | " \
           "4.0 [4.0, 4.0] | 0 / 2 |" in block


def test_the_personalisation_page_without_onset_assist_or_readme(store, tmp_path) -> None:
    results = [_seed_result(tmp_path, 5, ["generic", "ridge", "oracle"], 1.2, onset=False)]
    page = rpers.write_report(results, tmp_path / "docs", tmp_path / "absent.md", command="x").read_text()
    assert not (tmp_path / "absent.md").exists()
    assert "Generated by `x` on 2024-05-06 (twin seeds 5;" in page and "What the models learn" not in page
    assert "| ridge (model) |" in page and "_assist |" not in page
    assert "| controller | seed 5 |\n|---|---|\n| generic | 0.60 [0.55, 0.65] |" in page
