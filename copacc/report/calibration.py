"""The calibration page: ``docs/calibration.md`` and its README block, from the newest calibration sweep.

:func:`write_calibration` reads only the MLflow store (the newest sweep that
:func:`copacc.run.calibration.run_calibration` fills) and writes ``docs/calibration.md``:

* the board of :data:`~copacc.evaluate.leaderboard.CALIBRATION_METRICS` — CRPS (first, lower is
  better), 90 % coverage (nearest 0.90 is better), 90 % width, energy score, MSE — with 95 %
  bootstrap intervals over events and ranks (:func:`copacc.evaluate.leaderboard.build_board`);
* the reliability table and diagram: the coverage of the central intervals at every level of
  :data:`~copacc.evaluate.scoring.RELIABILITY_LEVELS` against the nominal level, with intervals, and
  the **calibration error** — the mean over those levels of |coverage − level| (0 is perfect);
* which model is best calibrated (smallest calibration error) and which has the lowest CRPS;

and the README block between ``<!-- calibration:headline -->`` markers. Every number comes from the
store.

Examples
--------
>>> calibration_error(pd.Series({0.5: 0.55, 0.9: 0.85}))
0.05
"""

from __future__ import annotations

import datetime as _dt
import logging
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from copacc.evaluate.leaderboard import CALIBRATION_METRICS, Board, build_board, to_markdown
from copacc.evaluate.scoring import RELIABILITY_LEVELS, coverage_name
from copacc.report.blocks import headline_markers, write_headline
from copacc.run.calibration import EXPERIMENT

if TYPE_CHECKING:
    from copacc.run.leaderboard import Selection

__all__ = ["SUBSET", "calibration_error", "reliability_frame", "plot_reliability", "verdict", "write_calibration"]

_log = logging.getLogger("copacc.calibration")
_START, _END = headline_markers("calibration")


SUBSET = "all"                       #: the events of the reliability diagram (all training-mode events)


def calibration_error(coverage: pd.Series) -> float:
    """Mean over nominal levels (the index) of |empirical coverage − level|; NaN if none is known."""
    c = coverage.dropna()
    if c.empty:
        return float("nan")
    return float(np.round(np.mean(np.abs(c.to_numpy(float) - c.index.to_numpy(float))), 12))


def reliability_frame(board: Board, levels: Sequence[float] = RELIABILITY_LEVELS,
                      subset: str = SUBSET) -> pd.DataFrame:
    """From a board over the ``test/<subset>/coverageNN`` metrics: one row per configuration and level
    (``label``, ``level``, ``coverage``, ``low``, ``high``)."""
    rows = []
    for _, r in board.table.iterrows():
        for q in levels:
            m = f"test/{subset}/{coverage_name(q)}"
            rows.append({"label": r["label"], "level": float(q), "coverage": r.get(m, np.nan),
                         "low": r.get(f"{m} low", np.nan), "high": r.get(f"{m} high", np.nan)})
    return pd.DataFrame(rows)


def plot_reliability(rel: pd.DataFrame, table: pd.DataFrame, path: Path) -> Path:
    """Left: empirical against nominal coverage per configuration (bars: 95 % intervals over events);
    right: 90 % coverage against 90 % width (calibration against sharpness)."""
    from copacc import plots
    fig, (ax, bx) = plots.plt.subplots(1, 2, figsize=(11, 4.2))
    labels = list(dict.fromkeys(rel["label"]))
    ax.plot([0.45, 1.0], [0.45, 1.0], color="0.5", lw=1, ls="--", label="calibrated")
    for i, lab in enumerate(labels):
        g = rel[rel["label"] == lab].dropna(subset=["coverage"])
        if g.empty:
            continue
        x = g["level"].to_numpy() + (i - (len(labels) - 1) / 2) * 0.004        # a little dodge per model
        ax.errorbar(x, g["coverage"], yerr=[g["coverage"] - g["low"], g["high"] - g["coverage"]], marker="o",
                    ms=4, lw=1.2, capsize=2, color=f"C{i % 10}", label=lab)
    ax.set_xlabel("nominal coverage of the central interval")
    ax.set_ylabel("empirical coverage (share of profile points inside)")
    ax.set_title("reliability, all test events (protocol cv)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    cov, wid = f"test/{SUBSET}/coverage90", f"test/{SUBSET}/width90"
    for i, lab in enumerate(labels):
        r = table[table["label"] == lab]
        if r.empty or cov not in r or pd.isna(r[cov].iloc[0]):
            continue
        bx.plot(r[wid].iloc[0], r[cov].iloc[0], "o", color=f"C{i % 10}")
        bx.annotate(lab, (r[wid].iloc[0], r[cov].iloc[0]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    bx.axhline(0.9, color="0.5", lw=1, ls="--")
    bx.set_xlabel("mean width of the 90 % intervals (m/s²)")
    bx.set_ylabel("coverage of the 90 % intervals")
    bx.set_title("calibration against sharpness", fontsize=9)
    bx.grid(alpha=0.3)
    return plots.save_figure(fig, path)


def _fmt(r: pd.Series, m: str, digits: str = ".3f") -> str:
    """Metric ``m`` of a board row with its interval, if it has one (``–`` when it has no value)."""
    v = r.get(m)
    if v is None or pd.isna(v):
        return "–"
    s = format(v, digits)
    if pd.notna(r.get(f"{m} low")):
        s += f" [{format(r[f'{m} low'], digits)}, {format(r[f'{m} high'], digits)}]"
    return s


def verdict(table: pd.DataFrame, errors: pd.Series) -> str:
    """The sentence of the README: which configuration is best calibrated, which has the lowest CRPS."""
    crps = f"test/{SUBSET}/crps"
    t = table.set_index("label")
    e = errors.dropna()
    if e.empty or crps not in t or t[crps].isna().all():
        return "No configuration has a predictive distribution in the store."
    best_cal, best_crps = e.idxmin(), t[crps].idxmin()
    cov = t.loc[best_cal, f"test/{SUBSET}/coverage90"]
    worst = e.idxmax()
    s = (f"**Best calibrated: {best_cal}** — calibration error {e[best_cal]:.3f} (mean |coverage − level| over "
         f"the levels {', '.join(f'{q:g}' for q in RELIABILITY_LEVELS)}; its 90 % intervals cover {cov:.3f}); "
         f"the least calibrated is {worst} ({e[worst]:.3f}). **Lowest CRPS: {best_crps}** "
         f"({t.loc[best_crps, crps]:.4f} m/s²)")
    s += "." if best_crps == best_cal else (f"; {best_cal}'s CRPS is {t.loc[best_cal, crps]:.4f} "
                                             f"(rank {t.loc[best_cal, f'{crps} rank']:g}).")
    return s


def _headline(table: pd.DataFrame, head: str) -> str:
    """The README block: each configuration's CRPS, 90 % coverage and width and calibration error, the
    verdict ``head`` and the reliability diagram."""
    rows = ["| configuration | CRPS (m/s², lower is better) | 90 % coverage (nearest 0.90) | 90 % width (m/s²) | "
            "calibration error |", "|---|---|---|---|---|"]
    for _, r in table.iterrows():
        err = r["calibration_error"]
        rows.append(f"| {r['label']} | {_fmt(r, f'test/{SUBSET}/crps', '.4f')} | "
                    f"{_fmt(r, f'test/{SUBSET}/coverage90')} | {_fmt(r, f'test/{SUBSET}/width90')} | "
                    f"{'–' if pd.isna(err) else f'{err:.3f}'} |")
    return "\n".join([
        "## How well calibrated are the predictive distributions?",
        "",
        "Every model returns a predictive distribution of the profile (`predict_dist`); scored per test event "
        "under the same protocol as the point metrics (cv 5 × 3, all training-mode events of the default "
        "twin), with 95 % bootstrap intervals over events:",
        "",
        *rows,
        "",
        head,
        "",
        "![reliability](docs/calibration/reliability.png)",
        "",
        "Reliability at every level, the energy score, what each distribution is and the timing: "
        "[docs/calibration.md](docs/calibration.md) (`python -m copacc.cli.calibration`).",
    ])


def _download_predictions(finished: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Each finished run's ``tables/predictions.csv``, by run id."""
    from copacc import tracking
    with tempfile.TemporaryDirectory() as tmp:
        return {rid: pd.read_csv(tracking.download_artifact(rid, "tables/predictions.csv", Path(tmp) / rid))
                for rid in finished["run_id"]}


def _boards(finished: pd.DataFrame, preds: dict[str, pd.DataFrame]) -> tuple[Board, pd.DataFrame, pd.Series]:
    """The board of the calibration metrics, the reliability frame and each configuration's calibration error."""
    reference = "paper" if (finished["label"].str.split(" · ").str[0] == "paper").any() else None
    board = build_board(finished, preds, list(CALIBRATION_METRICS), reference=reference)
    rel_board = build_board(finished, preds, [f"test/{SUBSET}/{coverage_name(q)}" for q in RELIABILITY_LEVELS],
                            reference=board.reference)
    rel = reliability_frame(rel_board)
    errors = pd.Series({lab: calibration_error(pd.Series(g["coverage"].to_numpy(), index=g["level"].to_numpy()))
                        for lab, g in rel.groupby("label", sort=False)}, dtype=float)
    return board, rel, errors


def _write_figure_and_tables(figdir: Path, caption: str, rel: pd.DataFrame, table: pd.DataFrame) -> Path:
    """Make ``figdir`` afresh and write the reliability figure, the board and the reliability table into it."""
    from copacc import plots
    if figdir.exists():
        shutil.rmtree(figdir)
    figdir.mkdir(parents=True)
    with plots.captioned(caption):
        fig = plot_reliability(rel, table, figdir / "reliability.png")
    table.to_csv(figdir / "board.csv", index=False)
    rel.to_csv(figdir / "reliability.csv", index=False)
    return fig


def _sweep_seconds(experiment: str, parent_run_id: str | None) -> float:
    """The wall time of the sweep's parent run, start to end (NaN when the store has no such run)."""
    from copacc import tracking
    runs = tracking.runs_frame(experiment)
    parent = runs[runs["run_id"] == parent_run_id]
    return (float((parent["end_time"] - parent["start_time"]).dt.total_seconds().iloc[0])
            if len(parent) else float("nan"))


def _speed_lines(finished: pd.DataFrame) -> list[str]:
    """The Markdown table of each run's fit-and-predict and predict_dist time (its ``time/`` metrics)."""
    speed = ["| configuration | fit and predict, all splits (s) | of which predict_dist and its scores (s) |",
             "|---|---|---|"]
    for _, r in finished.iterrows():
        cells = [r.get(f"metrics.time/{k}_s") for k in ("fit_predict", "predict_dist")]
        speed.append(f"| {str(r['label']).split(' · ')[0]} | "
                     + " | ".join("" if v is None or pd.isna(v) else f"{v:.1f}" for v in cells) + " |")
    return speed


def _reliability_lines(rel: pd.DataFrame, errors: pd.Series) -> list[str]:
    """The Markdown table of the coverage at every level and the calibration error, per configuration."""
    levels = [f"{q:g}" for q in RELIABILITY_LEVELS]
    lines = ["| configuration | " + " | ".join(f"coverage at {q}" for q in levels) + " | calibration error |",
             "|" + "---|" * (len(levels) + 2)]
    for lab in dict.fromkeys(rel["label"]):
        g = rel[rel["label"] == lab]
        cells = [("–" if pd.isna(r.coverage) else f"{r.coverage:.3f} [{r.low:.3f}, {r.high:.3f}]")
                 for r in g.itertuples()]
        err = errors.get(lab, np.nan)
        lines.append(f"| {lab} | " + " | ".join(cells) + f" | {'–' if pd.isna(err) else f'{err:.3f}'} |")
    return lines


def _timing_text(elapsed: float, command_s: float | None) -> str:
    """The sweep's wall time and, if known, the sweep command's, in words."""
    timing = f"**{elapsed:.0f} s** wall time for the sweep (parent run, start to end)"
    if command_s is not None:
        timing += f", {command_s:.0f} s for the sweep command"
    return timing


def _page_lines(experiment: str, sel: Selection, board: Board, rel_lines: list[str], head: str, timing: str,
                speed: list[str]) -> list[str]:
    """The lines of docs/calibration.md: protocol, what each distribution is, the board, reliability, speed."""
    from copacc.run.identity import code_digest
    n_folds = int(sel.finished.get("params.protocol.n_folds", pd.Series([0])).iloc[0])
    n_rep = int(sel.finished.get("params.protocol.n_repeats", pd.Series([0])).iloc[0])
    strata = sel.finished["stratum"].nunique()
    return [
        "# Calibration of the predictive distributions",
        "",
        f"Generated by `python -m copacc.cli.calibration` on {_dt.date.today().isoformat()} from the MLflow store "
        f"(experiment `{experiment}`, sweep `{sel.parent_run_id}`, code digest `{code_digest()}`). Do not edit: "
        "rerun the command.",
        "",
        f"**Protocol** `cv`: repeated stratified {n_folds}-fold cross-validation × {n_rep} repeats over the "
        f"training-mode events of the default twin ({strata} data set(s)); every score is computed per test event "
        "from the model fitted on that split's training events, as the point metrics are. **Numbers**: the "
        "estimate with its 95 % percentile bootstrap interval over events and the rank (1 = best).",
        "",
        "**What each model's distribution is** (docs: `copacc.zoo.distribution` and each model's `predict_dist`): "
        "per event a Gaussian mixture over the profile, the points independent given the component. The paper "
        "pipeline: the mixture over the classifier's clusters (weights `predict_proba`, means centroid + decoded "
        "residual, spread the within-cluster spread of the training profiles around the centroid — conservative: "
        "it ignores what the decoder explains); its MSE is of its hard prediction, its CRPS of the mixture. GPR: "
        "the GP posteriors (with the fitted noise) mapped through the PCA, plus the PCA truncation variance. GMR: "
        "the conditional mixture. MLP: its prediction with a homoscedastic spread from its early-stopping "
        "validation residuals. Ridge, kNN, mean: their prediction with a homoscedastic spread from exact "
        "leave-one-out residuals (the mean model's is the climatology, the reference of a CRPS skill score).",
        "",
        "**Scores**: `crps` — the mean over the profile's points of the CRPS of each point's marginal (m/s²; for a "
        "point forecast it is the MAE); `coverage90` — the share of the profile's points inside their central 90 % "
        "interval (nearest 0.90 is best); `width90` — the mean width of those intervals (m/s²); `energy` — the "
        "energy score of the whole profile with the RMS norm (m/s², 100 draws per event, seeded; it depends on the "
        "independence of the points that every model here assumes).",
        "",
        to_markdown(board),
        "",
        *(f"- note: {n}" for n in board.notes),
        *(f"- not finished: {r.label} ({r.status}) {r.error}" for r in sel.not_finished.itertuples()),
        "",
        "## Reliability",
        "",
        "Coverage of the central intervals at each nominal level, all test events (estimate [95 % interval]); "
        "the calibration error is the mean over the levels of |coverage − level|.",
        "",
        *rel_lines,
        "",
        head,
        "",
        "![reliability](calibration/reliability.png)",
        "",
        "## Speed",
        "",
        f"{len(sel.finished)} finished configuration(s) × {n_folds} folds × {n_rep} repeats (plus one refit each) on "
        f"this 2-core machine, joblib launcher with 2 processes: {timing}. Per run, from its `time/` metrics:",
        "",
        *speed,
        "",
    ]


def write_calibration(docs: Path = Path("docs"), readme: Path | None = Path("docs/findings.md"),
                      experiment: str = EXPERIMENT, command_s: float | None = None) -> Path:
    """Write ``docs/calibration.md``, ``docs/calibration/`` (figure, tables) and the README block from
    the newest sweep of ``experiment``; ``command_s`` is the wall time of the sweep command, if run."""
    from copacc.run.leaderboard import select_runs
    sel = select_runs(experiment, "latest")
    if sel.finished.empty:
        raise ValueError(f"no FINISHED run in the newest sweep of {experiment!r}")
    board, rel, errors = _boards(sel.finished, _download_predictions(sel.finished))
    table = board.table.assign(calibration_error=board.table["label"].map(errors))
    fig = _write_figure_and_tables(docs / "calibration", f"copacc calibration ({experiment}, sweep "
                                   f"{str(sel.parent_run_id)[:8]})", rel, table)
    timing = _timing_text(_sweep_seconds(experiment, sel.parent_run_id), command_s)
    head = verdict(table, errors)
    lines = _page_lines(experiment, sel, board, _reliability_lines(rel, errors), head, timing,
                        _speed_lines(sel.finished))
    out = docs / "calibration.md"
    out.write_text("\n".join(lines))
    _log.info("written %s and %s", out, fig)
    write_headline(readme, "calibration", _headline(table, head))
    return out
