"""The crossover page: ``docs/crossover.md``, its figure and tables and the README block, from the crossover sweep.

:func:`write_crossover` reads the newest crossover sweep through :func:`copacc.run.crossover.collect`,
summarises it (:func:`copacc.run.crossover.summarise`: per level and configuration, intervals and the
paired hybrid-against-regressor tests) and writes ``docs/crossover.md`` (the tables, the figure, the
verdicts), the figure and CSV tables under ``docs/crossover/``, the README block between
``<!-- crossover:headline -->`` markers, and logs figure and tables to the sweep's parent run.

Examples
--------
>>> sorted(_TITLES) == sorted(METRICS)
True
"""

from __future__ import annotations

import datetime as _dt
import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from copacc.report.blocks import write_headline
from copacc.run.crossover import CONFIGS, EXPERIMENT, HYBRIDS, KEY, METRICS, REGRESSORS, collect, summarise

__all__ = ["plot_crossover", "pivot", "verdicts", "write_crossover"]

_log = logging.getLogger("copacc.crossover")


_TITLES = {"mse": "override MSE (m²/s⁴)", "peak_accel_err": "override peak-acceleration error (m/s²)",
           "w1_peak": "Wasserstein-1, predicted vs true peaks (m/s²)"}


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


def write_crossover(docs: Path = Path("docs"), readme: Path | None = Path("docs/findings.md"),
                    experiment: str = EXPERIMENT, hybrids: Sequence[str] = HYBRIDS,
                    regressors: Sequence[str] = REGRESSORS, parents: Sequence[str] = ("latest",)) -> Path:
    """Write ``docs/crossover.md``, ``docs/crossover/`` and the README block from the newest sweep."""
    from copacc import tracking
    from copacc.run.identity import code_digest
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
    head = [f"![crossover](docs/crossover/{fig.name})", "", *pivot(est, "mse"), "", *pivot(est, "w1_peak"), "",
            *(f"- {v}" for v in verdicts(cmp, ("mse", "w1_peak"))), "",
            "Numbers, intervals and every paired test: [docs/crossover.md](docs/crossover.md) "
            "(`python -m copacc.cli.crossover`)."]
    write_headline(readme, "crossover", "\n".join(head))
    if col.parent_run_ids:                    # logged to the (first) sweep the page describes
        for p in sorted(out.iterdir()):
            tracking.log_file(p, "crossover", run_id=col.parent_run_ids[0])
        tracking.log_file(page, "crossover", run_id=col.parent_run_ids[0])
    return page
