"""The crossover: when does the hybrid beat regression? ``python -m copacc.cli.crossover``.

The twin's ``driver.intent_latent_sd`` sets how much of the driver's intent the 11 context features
hide (docs/twin-realism.md). :func:`crossover_command` sweeps it (:data:`LEVELS`, ≥ 5 values) over
:data:`SEEDS` (twin seeds: one data set each) for :data:`CONFIGS` — the paper's hybrid, the strongest
hybrid the zoo composes (``experiment=hybrid/strong``: K by the gap statistic, a GPR residual
decoder, soft prediction) and the regressors GPR, ridge and MLP — under ``protocol=cv`` (5 folds, one
repeat: every event tested once per data set), one Hydra multirun into the MLflow experiment
``crossover``. :func:`collect` then reads only the store (the newest sweep) and :func:`summarise`
computes, per level and configuration, on the override events pooled over the data sets:

* override MSE and peak-acceleration error, with 95 % percentile bootstrap intervals over events
  (stratified by data set);
* the Wasserstein-1 distance between the predicted and the true peak accelerations (the paper's
  distributional view: regression to the mean widens it even where per-event errors tie), per data
  set and averaged over them, with an interval from resampling events within each data set;
* each hybrid against each regressor: the paired difference (Wilcoxon signed-rank on the per-event
  errors; for the Wasserstein distance a paired bootstrap interval), Holm-corrected over the six
  hybrid-regressor pairs of a level and metric.

:func:`copacc.report.crossover.write_crossover` writes the page from them.

Examples
--------
>>> level_of("experiment=paper twin.driver.intent_latent_sd=0.3 seed=1")
0.3
>>> len(LEVELS) >= 5 and CONFIGS[:2]
('paper', 'hybrid/strong')
"""

from __future__ import annotations

import logging
import re
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["LEVELS", "SEEDS", "CONFIGS", "HYBRIDS", "REGRESSORS", "EXPERIMENT", "crossover_command", "run_crossover",
           "level_of", "collect", "repair_commands", "repair_sweep", "summarise", "wasserstein_interval"]

_log = logging.getLogger("copacc.crossover")

LEVELS: tuple[float, ...] = (0.0, 0.15, 0.3, 0.45, 0.6)   #: twin.driver.intent_latent_sd values
SEEDS = "0,1,2"                                          #: twin seeds (data sets) per level
HYBRIDS: tuple[str, ...] = ("paper", "hybrid/strong")
REGRESSORS: tuple[str, ...] = ("baseline/gpr", "baseline/ridge", "baseline/mlp")
CONFIGS: tuple[str, ...] = HYBRIDS + REGRESSORS
EXPERIMENT = "crossover"
KEY = "twin.driver.intent_latent_sd"
METRICS: tuple[str, ...] = ("mse", "peak_accel_err", "w1_peak")


def crossover_command(levels: Sequence[float] = LEVELS, seeds: str = SEEDS, configs: Sequence[str] = CONFIGS,
                      n_jobs: int = 2, extra: Sequence[str] = ()) -> list[str]:
    """The Hydra multirun of the crossover (data set outermost, so a simulated data set is reused at once)."""
    return [sys.executable, "-m", "copacc.cli.train", "--multirun", f"{KEY}={','.join(map(str, levels))}",
            f"seed={seeds}", f"experiment={','.join(configs)}", "protocol=cv", "protocol.n_repeats=1",
            f"experiment_name={EXPERIMENT}", "progress=false", "hydra/launcher=joblib",
            f"hydra.launcher.n_jobs={n_jobs}", *extra]


def run_crossover(**kw: object) -> float:
    """Run the sweep; returns its wall time (s). Failed jobs are reported on the page, not raised."""
    from copacc.run.multirun import run_multirun
    return run_multirun(crossover_command(**kw))                      # type: ignore[arg-type]


def level_of(overrides: str) -> float:
    """The latent-intent level of a job from its overrides (the twin default if it sets none)."""
    m = re.search(rf"(?:^|\s){re.escape(KEY)}=(\S+)", overrides or "")
    if m:
        return float(m.group(1))
    from copacc.data.twin.config_behaviour import DriverConfig
    return float(DriverConfig().intent_latent_sd)


def _config_of(label: str) -> str:
    return str(label).split(" · ")[0]


@dataclass
class Collected:
    """Per-event override values of every finished run of the sweep(s), and what did not finish."""

    events: pd.DataFrame       #: level, config, stratum, run_id, trip, event, mse, peak_accel_err, peak_true, peak_pred
    not_finished: pd.DataFrame  #: label, status, error
    parent_run_ids: list[str]
    n_jobs: int


def _job_key(r: pd.Series) -> tuple[str, float, str]:
    return _config_of(r["label"]), level_of(r.get("tags.job_overrides", "") or ""), str(r.get("params.seed", ""))


def collect(experiment: str = EXPERIMENT, parents: Sequence[str] = ("latest",)) -> Collected:
    """Read the runs of one sweep, or of a sweep and the sweeps that re-ran its failed jobs
    (``parents``, oldest first: a job's newest FINISHED run counts), and their per-event tables
    (override events only). A job that finished in none of them is listed as not finished."""
    from copacc import tracking
    from copacc.data.profiles import descriptors
    from copacc.run.leaderboard import select_runs
    runs = tracking.runs_frame(experiment).set_index("run_id")
    finished: dict[tuple, pd.Series] = {}
    failed: dict[tuple, pd.Series] = {}
    pids = []
    for parent in parents:
        sel = select_runs(experiment, parent)
        pids.append(sel.parent_run_id)
        for _, r in sel.finished.iterrows():
            finished[_job_key(r)] = r
        for _, r in sel.not_finished.iterrows():
            info = runs.loc[r["run_id"]] if r["run_id"] in runs.index else pd.Series(dtype=object)
            key = _job_key(pd.concat([r, info]))
            failed[key] = r
    not_finished = pd.DataFrame([r for k, r in failed.items() if k not in finished],
                                columns=["run_id", "label", "status", "error"])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for key, r in finished.items():
            rid = r["run_id"]
            pred = pd.read_csv(tracking.download_artifact(rid, "tables/predictions.csv", Path(tmp) / rid))
            prof = pd.read_parquet(tracking.download_artifact(rid, "tables/profiles.parquet", Path(tmp) / rid))
            pred, prof = pred[pred["mode"] == "override"], prof[prof["mode"] == "override"]
            peaks = pd.DataFrame({
                "trip": prof["trip"].to_numpy(), "event": prof["event"].to_numpy(),
                "peak_true": [descriptors(np.asarray(a), d)["peak_accel"] for a, d in zip(prof["true"], prof["duration_s"])],
                "peak_pred": [descriptors(np.asarray(a), d)["peak_accel"]
                              for a, d in zip(prof["prediction"], prof["duration_s"])]})
            per = pred.groupby(["trip", "event"])[["mse", "peak_accel_err"]].mean()      # mean over repeats
            pk = peaks.groupby(["trip", "event"]).mean()
            df = per.join(pk).reset_index()
            df.insert(0, "run_id", rid)
            df.insert(0, "stratum", r["stratum"])
            df.insert(0, "config", key[0])
            df.insert(0, "level", key[1])
            rows.append(df)
    events = pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(
        columns=["level", "config", "stratum", "run_id", "trip", "event", "mse", "peak_accel_err", "peak_true",
                 "peak_pred"])
    return Collected(events, not_finished, [p for p in pids if p], len(finished) + len(not_finished))


def repair_commands(experiment: str = EXPERIMENT, parent: str = "latest") -> list[list[str]]:
    """One single-job multirun per job of the sweep that did not finish (its own overrides)."""
    from copacc import tracking
    from copacc.run.leaderboard import select_runs
    sel = select_runs(experiment, parent)
    with tempfile.TemporaryDirectory() as tmp:
        jobs = pd.read_csv(tracking.download_artifact(sel.parent_run_id, "tables/jobs.csv", Path(tmp)))
    bad = jobs[~jobs["status"].isin(["FINISHED", "REUSED"])]
    return [[sys.executable, "-m", "copacc.cli.train", "--multirun", *str(o).split(), "hydra/launcher=joblib",
             "hydra.launcher.n_jobs=1"] for o in bad["overrides"]]


def repair_sweep(parent: str = "latest", experiment: str = EXPERIMENT, extra: Sequence[str] = ()) -> list[str]:
    """Re-run the jobs of sweep ``parent`` that did not finish; returns the sweeps to read, oldest first."""
    from copacc.run.leaderboard import select_runs
    main_id = select_runs(experiment, parent).parent_run_id
    parents = [main_id]
    cmds = repair_commands(experiment, main_id)
    _log.info("%d job(s) of sweep %s to re-run", len(cmds), main_id)
    for cmd in cmds:
        subprocess.run([*cmd, *extra], check=False)
        pid = select_runs(experiment, "latest").parent_run_id
        if pid not in parents:
            parents.append(pid)
    return parents


def _w1_by_stratum(g: pd.DataFrame) -> float:
    from scipy.stats import wasserstein_distance
    return float(np.mean([wasserstein_distance(s["peak_true"], s["peak_pred"]) for _, s in g.groupby("stratum")]))


def wasserstein_interval(g: pd.DataFrame, other: pd.DataFrame | None = None, n_boot: int = 1000, level: float = 0.95,
                         random_state: int = 0) -> tuple[float, float, float]:
    """W1 between true and predicted peaks (mean over data sets) and its percentile bootstrap interval.

    Events are resampled within each data set; with ``other`` (the same events under another model)
    the statistic is the paired difference ``W1(g) − W1(other)`` on the same resampled events.

    Examples
    --------
    >>> g = pd.DataFrame({"stratum": "a", "trip": 0, "event": range(4), "peak_true": [1.0, 2, 3, 4],
    ...                   "peak_pred": [1.5, 2.5, 3.5, 4.5]})
    >>> [round(x, 3) for x in wasserstein_interval(g)]
    [0.5, 0.5, 0.5]
    """
    from scipy.stats import wasserstein_distance
    key = ["stratum", "trip", "event"]
    g = g.sort_values(key).reset_index(drop=True)
    if other is not None:
        other = other.sort_values(key).reset_index(drop=True)
        if not g[key].equals(other[key]):
            raise ValueError("paired Wasserstein interval: the two models were not tested on the same events")
    est = _w1_by_stratum(g) - (_w1_by_stratum(other) if other is not None else 0.0)
    rng = np.random.default_rng(random_state)
    idx = [np.flatnonzero(g["stratum"].to_numpy() == s) for s in g["stratum"].unique()]
    t, p = g["peak_true"].to_numpy(float), g["peak_pred"].to_numpy(float)
    q = other["peak_pred"].to_numpy(float) if other is not None else None
    boot = np.empty(n_boot)
    for b in range(n_boot):
        vals = []
        for ix in idx:
            s = rng.choice(ix, size=len(ix), replace=True)
            v = wasserstein_distance(t[s], p[s])
            vals.append(v - wasserstein_distance(t[s], q[s]) if q is not None else v)
        boot[b] = np.mean(vals)
    a = (1.0 - level) / 2.0
    return est, float(np.quantile(boot, a)), float(np.quantile(boot, 1.0 - a))


def summarise(events: pd.DataFrame, hybrids: Sequence[str] = HYBRIDS, regressors: Sequence[str] = REGRESSORS,
              n_boot: int = 2000, random_state: int = 0) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per (level, config) estimates with intervals, and the hybrid-vs-regressor comparisons."""
    from copacc.evaluate.statistics import bootstrap_ci, holm, paired_comparison
    est_rows, cmp_rows = [], []
    for lev, L in events.groupby("level"):
        for cfg, g in L.groupby("config", sort=False):
            row = {"level": lev, "config": cfg, "n_events": len(g), "n_datasets": g["stratum"].nunique()}
            for m in ("mse", "peak_accel_err"):
                r = bootstrap_ci(g[m].to_numpy(float), g["stratum"].to_numpy(), n_boot=n_boot, random_state=random_state)
                row.update({m: r.estimate, f"{m} low": r.low, f"{m} high": r.high})
            w, lo, hi = wasserstein_interval(g, n_boot=n_boot // 2, random_state=random_state)
            row.update({"w1_peak": w, "w1_peak low": lo, "w1_peak high": hi,
                        "spread_ratio": float(np.mean([s["peak_pred"].std() / s["peak_true"].std()
                                                       for _, s in g.groupby("stratum")]))})
            est_rows.append(row)
        by = {c: g.set_index(["stratum", "trip", "event"]).sort_index() for c, g in L.groupby("config")}
        for m in METRICS:
            pending = []
            for h in hybrids:
                for reg in regressors:
                    if h not in by or reg not in by:
                        continue
                    common = by[h].index.intersection(by[reg].index)
                    a, b = by[h].loc[common], by[reg].loc[common]
                    if m == "w1_peak":
                        d, lo, hi = wasserstein_interval(a.reset_index(), b.reset_index(), n_boot=n_boot // 2,
                                                         random_state=random_state)
                        p = np.nan
                    else:
                        pr = paired_comparison(a[m].to_numpy(float), b[m].to_numpy(float),
                                               a.index.get_level_values("stratum"), n_boot=n_boot,
                                               random_state=random_state)
                        d, lo, hi, p = pr.mean_diff, pr.low, pr.high, pr.p_value
                    pending.append({"level": lev, "metric": m, "hybrid": h, "regressor": reg, "diff": d,
                                    "diff low": lo, "diff high": hi, "p": p, "n": len(common)})
            ps = [r["p"] for r in pending if np.isfinite(r["p"])]
            adj = iter(holm(ps)) if ps else iter(())
            for r in pending:
                r["p_holm"] = next(adj) if np.isfinite(r["p"]) else np.nan
                sig = (r["p_holm"] < 0.05) if np.isfinite(r["p"]) else (r["diff high"] < 0 or r["diff low"] > 0)
                r["verdict"] = "tie" if not sig else ("hybrid better" if r["diff"] < 0 else "regressor better")
                cmp_rows.append(r)
    cmp_cols = ["level", "metric", "hybrid", "regressor", "diff", "diff low", "diff high", "p", "n", "p_holm", "verdict"]
    return pd.DataFrame(est_rows), pd.DataFrame(cmp_rows, columns=cmp_cols)


