"""The results page: ``docs/results.md`` and the README's results table, from the newest sweep of ``make results``.

:func:`write_results` reads only the MLflow store (the newest sweep of the experiment that
:func:`copacc.run.results.run_default_sweep` fills) and writes ``docs/results.md`` with the leaderboard,
the paired comparisons with the paper pipeline, the figures (``docs/results/``) and the time the sweep
took, and replaces the README's block between its ``<!-- results:headline -->`` markers. Every number
on the page comes from the store.

Examples
--------
>>> HEADLINE_METRICS[0]
'test/override/mse'
"""

from __future__ import annotations

import datetime as _dt
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from copacc.report.blocks import headline_markers, write_headline
from copacc.run.results import EXPERIMENT

if TYPE_CHECKING:
    from copacc.evaluate.leaderboard import Board
    from copacc.run.leaderboard import Selection

__all__ = ["HEADLINE_METRICS", "write_results"]

_START, _END = headline_markers("results")


#: the metrics of the results page (the first one orders the table)
HEADLINE_METRICS: tuple[str, ...] = ("test/override/mse", "test/override/peak_accel_err", "test/override/corr",
                                     "test/override/dtw", "test/all/mse", "test/all/peak_accel_err")


def _verdicts(board: Board, metrics: Sequence[str]) -> list[str]:
    """One sentence per configuration and headline metric: where the reference wins, loses or ties."""
    lines = []
    t = board.table.set_index("label")
    ref = board.reference
    for m in metrics[:2]:
        if f"{m} p_holm" not in t:
            continue
        better = "lower" if "corr" not in m else "higher"
        for lab, r in t.iterrows():
            if lab == ref or pd.isna(r.get(f"{m} p_holm")):
                continue
            d, p = r[f"{m} diff"], r[f"{m} p_holm"]
            worse_than_ref = (d > 0) if better == "lower" else (d < 0)
            if p < 0.05:
                word = f"{ref} is better" if worse_than_ref else f"{lab} is better"
            else:
                word = "no significant difference"
            lines.append(f"- {m}: **{lab}** vs {ref}: Δ = {d:+.3g} [{r[f'{m} diff low']:+.3g}, "
                         f"{r[f'{m} diff high']:+.3g}], Holm-corrected p = {p:.2g} → {word}")
    return lines


def _summary(board: Board, metric: str) -> str:
    """One sentence: which configurations the reference beats, loses to and ties with on ``metric``."""
    t = board.table.set_index("label")
    ref = board.reference
    if f"{metric} p_holm" not in t or ref not in t.index:
        return ""
    lower = "corr" not in metric
    won, lost, tied = [], [], []
    for lab, r in t.iterrows():
        if lab == ref or pd.isna(r.get(f"{metric} p_holm")):
            continue
        d, p = r[f"{metric} diff"], r[f"{metric} p_holm"]
        item = f"{lab} ({d:+.3g}, p = {p:.2g})"
        if p >= 0.05:
            tied.append(item)
        elif (d > 0) == lower:
            won.append(item)
        else:
            lost.append(item)
    est = t.loc[ref]
    head = (f"**{metric}**: {ref} {est[metric]:.4g} [{est[f'{metric} low']:.3g}, {est[f'{metric} high']:.3g}], "
            f"rank {est[f'{metric} rank']:g} of {len(t)}")
    parts = [f"significantly better than {', '.join(won)}" if won else "significantly better than none",
             f"significantly worse than {', '.join(lost)}" if lost else "significantly worse than none",
             f"not significantly different from {', '.join(tied)}" if tied else ""]
    return head + " — " + "; ".join(x for x in parts if x) + " (Δ = other − paper, Holm-corrected p)."


def _board(sel: Selection, metrics: Sequence[str]) -> Board:
    """The board of the selection against the paper pipeline, or against the best when the paper has no finished
    run (and a note that says so)."""
    from copacc.run.leaderboard import make_board
    try:
        board = make_board(sel, list(metrics), reference="paper")
    except ValueError as err:       # the paper pipeline did not finish: compare with the best, and say so
        if "reference" not in str(err):
            raise
        board = make_board(sel, list(metrics))
        board.notes.append(f"the paper pipeline has no finished run ({err}); Δ is against {board.reference}")
    return board


def _sweep_seconds(experiment: str, parent_run_id: str | None) -> float:
    """The wall time of the sweep's parent run, start to summary."""
    from copacc import tracking
    runs = tracking.runs_frame(experiment)
    parent = runs[runs["run_id"] == parent_run_id].iloc[0]
    return (parent["end_time"] - parent["start_time"]).total_seconds()


def _jobs(parent_run_id: str | None, figdir: Path) -> pd.DataFrame:
    """The sweep's jobs table, downloaded from its parent run; written to ``figdir`` without overrides and errors."""
    from copacc import tracking
    jobs_csv = tracking.download_artifact(parent_run_id, "tables/jobs.csv", figdir / "_tmp")
    jobs = pd.read_csv(jobs_csv)
    shutil.rmtree(figdir / "_tmp")
    jobs.drop(columns=["overrides", "error"]).to_csv(figdir / "jobs.csv", index=False)
    return jobs


def _page_lines(experiment: str, sel: Selection, board: Board, metrics: Sequence[str], figs: Sequence[Path],
                jobs: pd.DataFrame, elapsed: float) -> list[str]:
    """The lines of docs/results.md: protocol, leaderboard, where the paper pipeline wins and loses, figures, speed."""
    from copacc.evaluate.leaderboard import to_markdown
    from copacc.run.identity import code_digest
    strata = sel.finished["stratum"].nunique()
    versions = {d: _version(d) for d in ("numpy", "scikit-learn", "torch", "mlflow")}
    n_cfg, n_rep = len(board.table), int(sel.finished.get("params.protocol.n_repeats", pd.Series([0])).iloc[0])
    n_folds = int(sel.finished.get("params.protocol.n_folds", pd.Series([0])).iloc[0])
    return [
        "# Results on the default twin",
        "",
        f"Generated by `make results` on {_dt.date.today().isoformat()} from the MLflow store (experiment "
        f"`{experiment}`, sweep `{sel.parent_run_id}`, code digest `{code_digest()}`; "
        + ", ".join(f"{k} {v}" for k, v in versions.items()) + "). Do not edit: rerun `make results`.",
        "",
        f"**Protocol** `cv`: repeated stratified {n_folds}-fold cross-validation × {n_rep} repeats over the "
        f"training-mode events (manual and override), every event tested once per repeat; {strata} data set(s) "
        "(twin seeds). **Numbers**: the estimate with its 95 % percentile bootstrap interval over events "
        "(stratified by data set, 2000 resamples) and the rank (1 = best). **Δ**: the paired difference with "
        "the paper pipeline (`paper`) on the same events, two-sided Wilcoxon signed-rank test, Holm-corrected "
        "over the configurations compared.",
        "",
        to_markdown(board),
        "",
        *(f"- note: {n}" for n in board.notes),
        *(f"- not finished: {r.label} ({r.status}) {r.error}" for r in sel.not_finished.itertuples()),
        "",
        "## Where the paper pipeline wins and loses",
        "",
        *(f"- {_summary(board, m)}" for m in metrics if _summary(board, m)),
        "",
        "Every paired comparison of the first two metrics:",
        "",
        *_verdicts(board, metrics),
        "",
        "## Figures",
        "",
        *(f"![{p.stem}](results/figures/{p.name})" for p in figs),
        "",
        "## Speed",
        "",
        f"{len(jobs)} configurations ({n_cfg} finished) × {n_folds} folds × {n_rep} repeats (plus one refit each) "
        f"on this 2-core machine, joblib launcher with 2 processes: **{elapsed:.0f} s** wall time for the sweep, "
        f"{_cache_state(sel.finished)}; {_dominant(jobs, sel.finished)}"
        + (" (with reused runs the sweep trains only what is new)" if (jobs["status"] == "REUSED").any() else "")
        + ". Per job (seconds, from the sweep's jobs table):",
        "",
        *_speed_table(jobs, sel.finished),
        "",
        "Reproduce the timing from scratch (a new store, nothing reused): `python benchmarks/bench_results.py`.",
        "",
    ]


def _readme_block(board: Board, metrics: Sequence[str]) -> str:
    """The README block: the board on the first three metrics and the summaries of the first two."""
    from copacc.evaluate.leaderboard import to_markdown
    headline = to_markdown(board, list(metrics[:3]))
    summary = "\n".join(f"- {_summary(board, m)}" for m in metrics[:2] if _summary(board, m))
    return (headline + "\n\n" + summary + "\n\n(protocol cv, default twin; generated by "
            "`make results`, details in [docs/results.md](docs/results.md))")


def write_results(docs: Path = Path("docs"), readme: Path | None = Path("README.md"), experiment: str = EXPERIMENT,
                  metrics: Sequence[str] = HEADLINE_METRICS) -> Path:
    """Write ``docs/results.md`` (and the README headline) from the newest sweep of ``experiment``."""
    from copacc.run.leaderboard import select_runs, write_board
    sel = select_runs(experiment, "latest")
    board = _board(sel, metrics)
    figdir = docs / "results"
    if figdir.exists():
        shutil.rmtree(figdir)
    files = write_board(board, sel, figdir, title=f"copacc results ({experiment})")
    elapsed = _sweep_seconds(experiment, sel.parent_run_id)
    jobs = _jobs(sel.parent_run_id, figdir)
    figs = [p for p in files if p.suffix == ".png"]
    out = docs / "results.md"
    out.write_text("\n".join(_page_lines(experiment, sel, board, metrics, figs, jobs, elapsed)))
    write_headline(readme, "results", _readme_block(board, metrics))
    return out


def _cache_state(finished: pd.DataFrame) -> str:
    """Whether the sweep simulated its data (cold cache) or found them cached, from the runs' data time."""
    t = finished.get("metrics.time/data_s", pd.Series(dtype=float)).max()
    return "the twin simulated in the sweep (cold cache)" if t > 5 else "the data from the cache"


def _dominant(jobs: pd.DataFrame, finished: pd.DataFrame) -> str:
    """What dominates the sweep's time, in words."""
    total = float(jobs["seconds"].sum())
    top = jobs.sort_values("seconds", ascending=False).head(5)
    fp = finished.get("metrics.time/fit_predict_s", pd.Series(dtype=float)).sum()
    return (f"the five slowest jobs ({', '.join(lab.split(' · ')[0] for lab in top['label'])}) take "
            f"{top['seconds'].sum() / total:.0%} of the {total:.0f} job-seconds, and fitting and predicting the "
            f"splits {fp / total:.0%} of all of them")


def _speed_table(jobs: pd.DataFrame, finished: pd.DataFrame) -> list[str]:
    """Per job: status, wall seconds, and where a trained run's time went (its ``time/`` metrics)."""
    parts = ["data", "fit_predict", "refit", "logging"]
    head = "| configuration | status | job (s) | " + " | ".join(f"{p} (s)" for p in parts) + " |"
    out = [head, "|" + "---|" * (3 + len(parts))]
    by_run = finished.set_index("run_id")
    for r in jobs.sort_values("job_num").itertuples():
        cells = []
        for p in parts:
            key = f"metrics.time/{p}_s"
            v = by_run.loc[r.run_id, key] if r.status == "FINISHED" and r.run_id in by_run.index and key in by_run else None
            cells.append("" if v is None or pd.isna(v) else f"{v:.1f}")
        out.append(f"| {r.label.split(' · ')[0]} | {r.status} | {r.seconds:.0f} | " + " | ".join(cells) + " |")
    return out


def _version(dist: str) -> str:
    """The installed version of distribution ``dist`` (``?`` when it is not installed)."""
    from importlib.metadata import version
    try:
        return version(dist)
    except Exception:  # noqa: BLE001
        return "?"
