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

:func:`write_crossover` writes ``docs/crossover.md`` (the tables, the figure, the verdicts), the
figure and CSV tables under ``docs/crossover/``, the README block between
``<!-- crossover:headline -->`` markers, and logs figure and tables to the sweep's parent run.

Examples
--------
>>> level_of("experiment=paper twin.driver.intent_latent_sd=0.3 seed=1")
0.3
>>> len(LEVELS) >= 5 and CONFIGS[:2]
('paper', 'hybrid/strong')
"""

from __future__ import annotations

import datetime as _dt
import logging
import re
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["LEVELS", "SEEDS", "CONFIGS", "HYBRIDS", "REGRESSORS", "EXPERIMENT", "crossover_command", "run_crossover",
           "level_of", "collect", "repair_commands", "repair_sweep", "summarise", "wasserstein_interval", "pivot", "verdicts",
           "write_crossover"]

_log = logging.getLogger("copacc.crossover")

LEVELS: tuple[float, ...] = (0.0, 0.15, 0.3, 0.45, 0.6)   #: twin.driver.intent_latent_sd values
SEEDS = "0,1,2"                                          #: twin seeds (data sets) per level
HYBRIDS: tuple[str, ...] = ("paper", "hybrid/strong")
REGRESSORS: tuple[str, ...] = ("baseline/gpr", "baseline/ridge", "baseline/mlp")
CONFIGS: tuple[str, ...] = HYBRIDS + REGRESSORS
EXPERIMENT = "crossover"
KEY = "twin.driver.intent_latent_sd"
METRICS: tuple[str, ...] = ("mse", "peak_accel_err", "w1_peak")
_TITLES = {"mse": "override MSE (m²/s⁴)", "peak_accel_err": "override peak-acceleration error (m/s²)",
           "w1_peak": "Wasserstein-1, predicted vs true peaks (m/s²)"}
_START, _END = "<!-- crossover:headline -->", "<!-- /crossover:headline -->"


def crossover_command(levels: Sequence[float] = LEVELS, seeds: str = SEEDS, configs: Sequence[str] = CONFIGS,
                      n_jobs: int = 2, extra: Sequence[str] = ()) -> list[str]:
    """The Hydra multirun of the crossover (data set outermost, so a simulated data set is reused at once)."""
    return [sys.executable, "-m", "copacc.cli.train", "--multirun", f"{KEY}={','.join(map(str, levels))}",
            f"seed={seeds}", f"experiment={','.join(configs)}", "protocol=cv", "protocol.n_repeats=1",
            f"experiment_name={EXPERIMENT}", "progress=false", "hydra/launcher=joblib",
            f"hydra.launcher.n_jobs={n_jobs}", *extra]


def run_crossover(**kw: object) -> float:
    """Run the sweep; returns its wall time (s). Failed jobs are reported on the page, not raised."""
    cmd = crossover_command(**kw)                                     # type: ignore[arg-type]
    _log.info("running: %s", " ".join(cmd[1:]))
    t = time.perf_counter()
    r = subprocess.run(cmd, check=False)
    if r.returncode:
        _log.warning("the sweep exited with status %d (failed jobs are listed on the page)", r.returncode)
    return time.perf_counter() - t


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


def plot_crossover(est: pd.DataFrame, path: Path, hybrids: Sequence[str] = HYBRIDS) -> Path:
    """Override MSE, peak-acceleration error and W1 of the peaks against the latent-intent level."""
    import matplotlib.pyplot as plt

    from copacc import plots
    fig, axes = plt.subplots(1, 3, figsize=(13.5, 4.0))
    configs = list(dict.fromkeys([*[c for c in CONFIGS if c in set(est["config"])], *est["config"]]))
    width = 0.012 * (len(configs) - 1)
    for ax, m in zip(axes, METRICS):
        for i, c in enumerate(configs):
            g = est[est["config"] == c].sort_values("level")
            x = g["level"].to_numpy(float) + (i * 0.012 - width / 2)
            y = g[m].to_numpy(float)
            err = np.vstack([y - g[f"{m} low"].to_numpy(float), g[f"{m} high"].to_numpy(float) - y])
            style = "-" if c in hybrids else "--"
            ax.errorbar(x, y, yerr=err, fmt="o" + style, ms=4, capsize=2.5, lw=1.3, label=c)
        ax.set_xlabel("intent_latent_sd\n(urgency hidden from the context)", fontsize=9)
        ax.set_title(_TITLES[m], fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("When does the hybrid beat regression? Override events, 95 % intervals "
                 "(solid: hybrids, dashed: regressors)", fontsize=10)
    return plots.save_figure(fig, path)


def _fmt(r: pd.Series, m: str) -> str:
    return f"{r[m]:.3f} [{r[f'{m} low']:.3f}, {r[f'{m} high']:.3f}]"


def _tables(est: pd.DataFrame, cmp: pd.DataFrame, n_pairs: int) -> list[str]:
    lines = ["| latent sd | configuration | events (data sets) | override MSE | peak error (m/s²) | "
             "W1 of peaks (m/s²) | spread ratio |", "|---|---|---|---|---|---|---|"]
    order = {c: i for i, c in enumerate(dict.fromkeys([*CONFIGS, *est["config"]]))}
    for _, r in est.sort_values(["level", "config"], key=lambda s: s.map(order) if s.name == "config" else s).iterrows():
        lines.append(f"| {r['level']:g} | {r['config']} | {r['n_events']} ({r['n_datasets']}) | {_fmt(r, 'mse')} | "
                     f"{_fmt(r, 'peak_accel_err')} | {_fmt(r, 'w1_peak')} | {r['spread_ratio']:.2f} |")
    lines += ["", "Each hybrid against each regressor (Δ = hybrid − regressor; negative: the hybrid is better; "
              f"p Holm-corrected over the {n_pairs} hybrid-regressor pairs of a level and metric; for W1 the verdict is the paired "
              "bootstrap interval):", "",
              "| latent sd | metric | hybrid | regressor | Δ [95 % interval] | p (Holm) | verdict |",
              "|---|---|---|---|---|---|---|"]
    for _, r in cmp.iterrows():
        p = "—" if not np.isfinite(r["p_holm"]) else f"{r['p_holm']:.2g}"
        lines.append(f"| {r['level']:g} | {r['metric']} | {r['hybrid']} | {r['regressor']} | {r['diff']:+.3f} "
                     f"[{r['diff low']:+.3f}, {r['diff high']:+.3f}] | {p} | {r['verdict']} |")
    return lines


def pivot(est: pd.DataFrame, metric: str) -> list[str]:
    """A compact Markdown table of ``metric``: one row per configuration, one column per level."""
    levels = sorted(est["level"].unique())
    order = list(dict.fromkeys([*[c for c in CONFIGS if c in set(est["config"])], *est["config"]]))
    e = est.set_index(["config", "level"])
    lines = [f"| {_TITLES[metric]} | " + " | ".join(f"sd {v:g}" for v in levels) + " |",
             "|---|" + "---|" * len(levels)]
    for c in order:
        cells = [(_fmt(e.loc[(c, v)], metric) if (c, v) in e.index else "") for v in levels]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return lines


def verdicts(cmp: pd.DataFrame, metrics: Sequence[str] = METRICS) -> list[str]:
    """Per metric and level: which hybrid beats every regressor, which pairs are significant, the rest tie.

    Examples
    --------
    >>> cmp = pd.DataFrame({"level": 0.3, "metric": "mse", "hybrid": ["h", "h"], "regressor": ["a", "b"],
    ...                     "verdict": ["hybrid better", "tie"]})
    >>> verdicts(cmp, ("mse",))
    ['latent sd 0.3, mse: no hybrid beats every regressor; better: h < a; the other pairs tie']
    """
    out = []
    cmp = cmp[cmp["metric"].isin(list(metrics))].assign(order=lambda d: d["metric"].map(list(metrics).index))
    for (_, lev, m), g in cmp.groupby(["order", "level", "metric"], sort=True):
        beats = [h for h, gh in g.groupby("hybrid", sort=False) if (gh["verdict"] == "hybrid better").all()]
        won = [f"{r['hybrid']} < {r['regressor']}" for _, r in g.iterrows() if r["verdict"] == "hybrid better"
               and r["hybrid"] not in beats]
        lost = [f"{r['hybrid']} > {r['regressor']}" for _, r in g.iterrows() if r["verdict"] == "regressor better"]
        head = (f"{' and '.join(beats)} {'beats' if len(beats) == 1 else 'beat'} every regressor" if beats
                else "no hybrid beats every regressor")
        parts = [head] + ([f"better: {', '.join(won)}"] if won else []) + \
            ([f"significantly worse: {', '.join(lost)}"] if lost else [])
        n_sig = len(won) + len(lost) + sum((g["hybrid"] == h).sum() for h in beats)
        if n_sig < len(g):
            parts.append("the other pairs tie" if n_sig else "every pair ties")
        out.append(f"latent sd {lev:g}, {m}: " + "; ".join(parts))
    return out


def write_crossover(docs: Path = Path("docs"), readme: Path | None = Path("README.md"),
                    experiment: str = EXPERIMENT, hybrids: Sequence[str] = HYBRIDS,
                    regressors: Sequence[str] = REGRESSORS, parents: Sequence[str] = ("latest",)) -> Path:
    """Write ``docs/crossover.md``, ``docs/crossover/`` and the README block from the newest sweep."""
    from copacc import tracking
    from copacc.run.identity import code_digest
    from copacc.run.results import replace_block
    col = collect(experiment, parents)
    if col.events.empty:
        raise ValueError(f"the newest sweep of experiment {experiment!r} has no finished run")
    est, cmp = summarise(col.events, hybrids, regressors)
    out = docs / "crossover"
    out.mkdir(parents=True, exist_ok=True)
    est.to_csv(out / "estimates.csv", index=False)
    cmp.to_csv(out / "comparisons.csv", index=False)
    fig = plot_crossover(est, out / "crossover.png", hybrids)
    runs = tracking.runs_frame(experiment).set_index("run_id")
    elapsed = sum((runs.loc[p, "end_time"] - runs.loc[p, "start_time"]).total_seconds() for p in col.parent_run_ids)
    sweeps = f"sweep `{col.parent_run_ids[0]}`" + (
        f" and the sweep(s) re-running its failed jobs {', '.join(f'`{p}`' for p in col.parent_run_ids[1:])}"
        if len(col.parent_run_ids) > 1 else "")
    seeds = col.events.groupby("level")["stratum"].nunique().min()
    kids = runs[runs.get("tags.mlflow.parentRunId", pd.Series(None, index=runs.index)).isin(col.parent_run_ids)]
    folds = "/".join(sorted(set(kids.get("params.protocol.n_folds", pd.Series(["?"])).dropna().astype(str))))
    reps = "/".join(sorted(set(kids.get("params.protocol.n_repeats", pd.Series(["?"])).dropna().astype(str))))
    lines = [
        "# The crossover: when does the hybrid beat regression?", "",
        f"Generated by `python -m copacc.cli.crossover` on {_dt.date.today().isoformat()} from the MLflow store "
        f"(experiment `{experiment}`, {sweeps}; code digest `{code_digest()}`). Do not edit: "
        "rerun the command (`--no-sweep` rewrites the page from the store).", "",
        f"**Design.** `{KEY}` ∈ {{{', '.join(f'{v:g}' for v in sorted(col.events['level'].unique()))}}} (how much "
        f"of the driver's urgency the context hides; docs/twin-realism.md) × {seeds} twin seeds (data sets) × "
        f"{len(est['config'].unique())} configurations: "
        f"{', '.join(dict.fromkeys([*[c for c in CONFIGS if c in set(est['config'])], *est['config']]))} "
        f"(hybrids: {', '.join(hybrids)}; regressors: {', '.join(regressors)}). "
        + ("`hybrid/strong` is the strongest hybrid the zoo composes: K by the gap statistic (never below "
           "5 members per cluster), a Gaussian-process residual decoder, and soft prediction (the classifier's "
           "probabilities weight every cluster's centroid + residual). " if "hybrid/strong" in hybrids else "")
        + f"Protocol `cv`: stratified {folds}-fold cross-validation × {reps} repeat(s), so every event of every "
        "data set is tested once per repeat; the numbers are "
        "over the override events pooled across the data sets (each data set weighs the same), with 95 % "
        "bootstrap intervals over events stratified by data set. W1 is the Wasserstein-1 distance between "
        "the predicted and the true peak accelerations of the override events (per data set, averaged); "
        "the spread ratio is sd(predicted peaks) / sd(true peaks) per data set, averaged (below 1: regression "
        "to the mean). A resampled W1 is biased upwards (resampling adds sampling noise to a distance), so "
        "its percentile interval sits mostly above the estimate; the paired W1 differences are less affected.", "",
        f"{col.n_jobs} jobs, {len(col.not_finished)} not finished; the sweep{'s' if len(col.parent_run_ids) > 1 else ''} "
        f"took {elapsed:.0f} s on this "
        "2-core machine (joblib, 2 processes, data sets simulated in the sweep when not cached).", "",
        *(f"- not finished: {r.label} ({r.status}) {r.error}" for r in col.not_finished.itertuples()), "",
        f"![crossover](crossover/{fig.name})", "",
        "## Verdicts", "", *(f"- {v}" for v in verdicts(cmp)), "",
        *pivot(est, "mse"), "", *pivot(est, "peak_accel_err"), "", *pivot(est, "w1_peak"), "",
        "## Numbers", "", *_tables(est, cmp, len(hybrids) * len(regressors)), "",
    ]
    page = docs / "crossover.md"
    page.write_text("\n".join(lines))
    if readme is not None and readme.is_file():
        head = [f"![crossover](docs/crossover/{fig.name})", "", *pivot(est, "mse"), "", *pivot(est, "w1_peak"), "",
                *(f"- {v}" for v in verdicts(cmp, ("mse", "w1_peak"))), "",
                "Numbers, intervals and every paired test: [docs/crossover.md](docs/crossover.md) "
                "(`python -m copacc.cli.crossover`)."]
        readme.write_text(replace_block(readme.read_text(), "\n".join(head), _START, _END))
    if col.parent_run_ids:                    # logged to the (first) sweep the page describes
        for p in sorted(out.iterdir()):
            tracking.log_file(p, "crossover", run_id=col.parent_run_ids[0])
        tracking.log_file(page, "crossover", run_id=col.parent_run_ids[0])
    return page
