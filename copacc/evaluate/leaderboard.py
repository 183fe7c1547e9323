"""The leaderboard of a comparison: per configuration and metric, a mean with a 95 % interval, a rank,
and a paired test against the reference configuration, Holm-corrected.

Input: one row per evaluated run (``run_id``, ``config_id``, ``label``, ``stratum`` — the data set,
i.e. its fingerprint or seed — and the run's logged metrics) and, per run, its per-event
predictions (the ``predictions.csv`` table of :mod:`copacc.run.train`: ``repeat``, ``trip``,
``event``, ``mode`` and one column per profile metric).

* **Units.** A metric ``test/<subset>/<name>`` is decomposed into per-event values: the rows of the
  subset (``all``, or the events of mode ``override`` / ``manual``), column ``<name>``, averaged over
  the CV repeats, one value per (stratum, trip, event). Its estimate is the mean over strata of the
  per-stratum means — exactly the run's logged metric for one seed, and the mean of the logged
  metrics over seeds. Model-specific metrics (``hybrid/test/<subset>/<name>``) decompose the same
  way; metrics that do not (accuracy, K) are shown as the mean of the runs' values, without interval.
* **Interval**: 95 % percentile bootstrap over events, stratified by data set
  (:func:`copacc.evaluate.statistics.bootstrap_ci`), 2000 resamples.
* **Paired comparison** with the reference (the paper pipeline by default) on the units both have:
  the mean difference with its bootstrap interval and the two-sided Wilcoxon signed-rank p-value,
  Holm-corrected over the configurations compared, per metric.
* **Ranks** by the estimate (rank 1 = best, by the metric's direction: an interval coverage
  ``coverage90`` is best nearest 0.90, :func:`copacc.evaluate.statistics.rank_keys`); with several
  data sets the Friedman test and the Nemenyi critical difference over them.
* **Predictive distributions.** The scores of :data:`copacc.evaluate.scoring.DIST_METRICS`
  (``test/<subset>/crps``, ``coverage90``, ``width90``, ``energy``) and the reliability columns
  (``coverage50`` … ``coverage95``) decompose per event like MSE. A configuration whose model has no
  predictive distribution has no such column: its cells are empty (NaN, a note says why), never 0.
  :data:`CALIBRATION_METRICS` is the board of calibration (``--calibration`` of the CLI).

Examples
--------
>>> import pandas as pd
>>> runs = pd.DataFrame({"run_id": ["a", "b"], "config_id": ["A", "B"], "label": ["ridge", "mean"],
...                      "stratum": ["s0", "s0"]})
>>> pa = pd.DataFrame({"repeat": 0, "trip": "t", "event": [1, 2, 3], "mode": "override", "mse": [1.0, 2.0, 3.0]})
>>> pb = pa.assign(mse=pa["mse"] + 1)
>>> b = build_board(runs, {"a": pa, "b": pb}, ["test/override/mse"], reference="ridge", n_boot=200)
>>> b.table[["label", "test/override/mse", "test/override/mse rank", "test/override/mse diff"]].values.tolist()
[['ridge', 2.0, 1.0, 0.0], ['mean', 3.0, 2.0, 1.0]]
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from copacc.evaluate.scoring import DIST_METRICS, RELIABILITY_LEVELS, coverage_name
from copacc.evaluate.statistics import (
    FriedmanResult,
    better,
    bootstrap_ci,
    direction,
    friedman_nemenyi,
    holm,
    paired_comparison,
    rank_keys,
    ranks,
)

__all__ = ["Board", "build_board", "unit_values", "decomposes", "distinct_labels", "DEFAULT_METRICS",
           "CALIBRATION_METRICS", "to_markdown", "to_console"]

#: the metrics of the default leaderboard (all decompose into per-event values)
DEFAULT_METRICS = ("test/override/mse", "test/override/peak_accel_err", "test/override/dtw", "test/override/corr",
                   "test/override/velocity_gained_err", "test/override/max_jerk_err", "test/all/mse",
                   "test/all/peak_accel_err")
#: the board of the predictive distributions (decompose per event; CRPS first)
CALIBRATION_METRICS = ("test/all/crps", "test/all/coverage90", "test/all/width90", "test/all/energy", "test/all/mse",
                       "test/override/crps", "test/override/coverage90")
_UNIT = ["stratum", "trip", "event"]
_DECOMPOSED = re.compile(r"^(?:hybrid/)?test/(all|override|manual)/([a-z_0-9]+)$")
#: per-event columns only models with a predictive distribution have
_DIST_COLUMNS = frozenset(DIST_METRICS) | {coverage_name(q) for q in RELIABILITY_LEVELS}


def distinct_labels(labels: Sequence[str]) -> tuple[list[str], list[str]]:
    """Drop the `` · ``-separated parts every label shares (``protocol=cv`` of a whole sweep); returns
    the shortened labels and the shared parts (the first part, the experiment, is always kept).

    Examples
    --------
    >>> distinct_labels(["paper · protocol=cv", "baseline/gpr · protocol=cv"])
    (['paper', 'baseline/gpr'], ['protocol=cv'])
    """
    parts = [lab.split(" · ") for lab in labels]
    if len(parts) < 2:
        return list(labels), []
    common = set.intersection(*(set(p[1:]) for p in parts))
    short = [" · ".join([p[0], *(x for x in p[1:] if x not in common)]) for p in parts]
    return (short, sorted(common)) if len(set(short)) == len(set(labels)) else (list(labels), [])


def decomposes(metric: str) -> bool:
    """Whether ``metric`` is a mean of per-event values (``[hybrid/]test/<subset>/<name>``)."""
    return bool(_DECOMPOSED.match(metric)) and not metric.endswith("/n_events") and metric.split("/")[-1] not in (
        "accuracy", "precision_macro", "recall_macro", "f1_macro", "ari_intent")


def unit_values(pred: pd.DataFrame, metric: str, stratum: str) -> pd.Series:
    """Per-event values of ``metric`` from one run's predictions (mean over repeats), indexed by
    (stratum, trip, event); NaN values (e.g. a correlation with a constant profile) are dropped."""
    m = _DECOMPOSED.match(metric)
    if m is None:
        raise ValueError(f"metric {metric!r} does not decompose into per-event values")
    subset, name = m.groups()
    if name not in pred:
        raise KeyError(f"metric {metric!r}: the predictions have no column {name!r} "
                       f"(columns: {', '.join(map(str, pred.columns))})")
    rows = pred if subset == "all" else pred[pred["mode"] == subset]
    v = rows.groupby(["trip", "event"])[name].mean().dropna()
    return pd.Series(v.to_numpy(float), index=pd.MultiIndex.from_tuples(
        [(stratum, t, e) for t, e in v.index], names=_UNIT), name=metric)


@dataclass
class Board:
    """A leaderboard (see the module docstring)."""

    table: pd.DataFrame                      #: one row per configuration
    metrics: list[str]
    reference: str
    units: dict[str, pd.DataFrame]           #: per metric: rows = units, columns = configuration labels
    friedman: dict[str, FriedmanResult] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def _units_by_label(runs: pd.DataFrame, predictions: Mapping[str, pd.DataFrame], m: str,
                    notes: list[str]) -> pd.DataFrame:
    """The per-unit values of metric ``m``, one column per configuration label (index: the units);
    a run without the predictive distribution ``m`` needs gives no value, and ``notes`` says so."""
    cols = {}
    name = m.rsplit("/", 1)[-1]
    for lab, g in runs.groupby("label", sort=False):
        parts = []
        for r in g.itertuples():
            if name in _DIST_COLUMNS and name not in predictions[r.run_id]:
                continue            # no predictive distribution: no value (NaN), not an error
            parts.append(unit_values(predictions[r.run_id], m, r.stratum))
        if len(parts) < len(g):
            notes.append(f"{m}: {lab} has no predictive distribution in {len(g) - len(parts)} of its "
                         f"{len(g)} run(s) (no {name!r} column): no value there")
        cols[lab] = pd.concat(parts) if parts else pd.Series(
            dtype=float, index=pd.MultiIndex.from_tuples([], names=_UNIT))
    return pd.DataFrame(cols)


def _paired_with_reference(out: pd.DataFrame, U: pd.DataFrame, m: str, order: Sequence[str], reference: str,
                           n_boot: int, level: float, random_state: int) -> None:
    """Fill ``out``'s columns ``<m> diff`` (low, high), ``<m> p``, ``<m> n_paired`` and ``<m> p_holm``: each
    configuration against the reference on the units both have (``U``: rows = units, columns = labels)."""
    p_raw = []
    for lab in order:
        both = U[[reference, lab]].dropna()
        i = out.index[out["label"] == lab][0]
        if lab == reference or both.empty:
            out.loc[i, [f"{m} diff", f"{m} diff low", f"{m} diff high"]] = [0.0, 0.0, 0.0] if lab == reference \
                else [np.nan] * 3
            continue
        pr = paired_comparison(both[lab].to_numpy(), both[reference].to_numpy(),
                               both.index.get_level_values("stratum"), n_boot=n_boot, level=level,
                               random_state=random_state)
        out.loc[i, [f"{m} diff", f"{m} diff low", f"{m} diff high", f"{m} p", f"{m} n_paired"]] = [
            pr.mean_diff, pr.low, pr.high, pr.p_value, pr.n]
        p_raw.append((i, pr.p_value))
    if p_raw:
        adj = holm([p for _, p in p_raw])
        for (i, _), pa in zip(p_raw, adj):
            out.loc[i, f"{m} p_holm"] = pa


def build_board(runs: pd.DataFrame, predictions: Mapping[str, pd.DataFrame], metrics: Sequence[str],
                reference: str | None = None, n_boot: int = 2000, level: float = 0.95,
                random_state: int = 0) -> Board:
    """The leaderboard of ``runs`` (FINISHED runs only; see the module docstring).

    Parameters
    ----------
    runs : DataFrame
        ``run_id``, ``config_id``, ``label``, ``stratum`` and ``metrics.<key>`` columns.
    predictions : mapping run_id -> DataFrame
        Each run's per-event predictions.
    metrics : sequence of str
        Metrics to tabulate; the first one orders the table.
    reference : str, optional
        Label of the reference configuration (default: ``"paper"`` if present, else the best by the
        first metric).
    """
    if runs.empty:
        raise ValueError("no finished run to compare")
    labels = runs.groupby("config_id")["label"].first()
    short, common = distinct_labels(labels.tolist())
    labels = pd.Series(short, index=labels.index)
    if labels.duplicated().any():      # two configurations, one label: tell them apart
        labels = pd.Series([f"{lab} [{cid[:6]}]" if labels.duplicated(keep=False)[cid] else lab
                            for cid, lab in labels.items()], index=labels.index)
    runs = runs.assign(label=runs["config_id"].map(labels))
    order = list(dict.fromkeys(runs["label"]))
    out = pd.DataFrame({"label": order})
    out["config_id"] = out["label"].map({v: k for k, v in labels.items()})
    out["n_runs"] = out["label"].map(runs.groupby("label").size())
    out["n_strata"] = out["label"].map(runs.groupby("label")["stratum"].nunique())
    units: dict[str, pd.DataFrame] = {}
    notes: list[str] = [f"common to every configuration: {' · '.join(common)}"] if common else []
    for m in metrics:
        if decomposes(m):
            units[m] = _units_by_label(runs, predictions, m, notes)[order]
            for lab in order:
                v = units[m][lab].dropna()
                if v.empty:
                    continue
                r = bootstrap_ci(v.to_numpy(), v.index.get_level_values("stratum"), n_boot=n_boot, level=level,
                                 random_state=random_state)
                i = out.index[out["label"] == lab][0]
                out.loc[i, [m, f"{m} low", f"{m} high", f"{m} n"]] = [r.estimate, r.low, r.high, r.n]
        else:
            key = f"metrics.{m}"
            means = runs.groupby("label")[key].mean() if key in runs else pd.Series(dtype=float)
            out[m] = out["label"].map(means)
            notes.append(f"{m}: mean of the runs' values (not a mean of per-event values: no interval, no test)")
    first = metrics[0]
    if first not in out or out[first].isna().all():
        raise ValueError(f"no configuration has a value of {first!r}")
    for m in metrics:
        if m in out:
            out[f"{m} rank"] = out["label"].map(ranks(dict(zip(out["label"], out[m].astype(float))), m))
    if reference is None:
        reference = "paper" if "paper" in order else out.sort_values(f"{first} rank")["label"].iloc[0]
    if reference not in order:
        raise ValueError(f"reference {reference!r} is not among the configurations: {', '.join(order)}")
    friedman: dict[str, FriedmanResult] = {}
    for m, U in units.items():
        _paired_with_reference(out, U, m, order, reference, n_boot, level, random_state)
        strata = U.index.get_level_values("stratum").unique()
        if len(strata) >= 2 and len(order) >= 3:
            scores = U.groupby(level="stratum").mean()[order].dropna(axis=1)
            friedman[m] = friedman_nemenyi(scores, m)
            if friedman[m].note:          # into the board's files (and the leaderboard command's notes)
                notes.append(f"{m}: {friedman[m].note}")
    if direction(first) == "target":      # nearest the nominal value first
        out = out.sort_values(first, key=lambda v: pd.Series(rank_keys(v, first), index=v.index),
                              na_position="last", ignore_index=True)
    else:
        asc = direction(first) == "lower"
        out = out.sort_values(first, ascending=asc, na_position="last", ignore_index=True)
    return Board(out, list(metrics), reference, units, friedman, notes)


def _cell(r: pd.Series, m: str) -> str:
    v = r.get(m)
    if v is None or pd.isna(v):
        return "–"
    s = f"{v:.4g}"
    if pd.notna(r.get(f"{m} low")):
        s += f" [{r[f'{m} low']:.3g}, {r[f'{m} high']:.3g}]"
    return s


def _diff_cell(r: pd.Series, m: str, reference: str) -> str:
    if r["label"] == reference:
        return "reference"
    d = r.get(f"{m} diff")
    if d is None or pd.isna(d):
        return "–"
    p = r.get(f"{m} p_holm")
    return f"{d:+.3g} [{r[f'{m} diff low']:+.3g}, {r[f'{m} diff high']:+.3g}], p = {p:.2g}"


def to_console(board: Board, width: int = 100) -> str:
    """The board for a terminal, at most ``width`` columns: configuration, runs, the first metric with its
    interval and rank, and its paired difference with the reference (every metric: the written files).

    Examples
    --------
    >>> t = pd.DataFrame({"label": ["ridge", "a-very-long-configuration-name · decoder=mlp"], "n_runs": [2, 2],
    ...                   "m": [0.1, 0.2], "m low": [0.08, 0.15], "m high": [0.12, 0.25], "m rank": [1.0, 2.0]})
    >>> print(to_console(Board(t, ["m"], "ridge", {}), width=60))
    configuration        runs m (lower is better)   Δ vs ridge
    ridge                   2 0.1 [0.08, 0.12] (1)  reference
    a-very-long-configu…    2 0.2 [0.15, 0.25] (2)  –
    """
    first = board.metrics[0]
    rows = [(str(r["label"]), str(int(r["n_runs"])),
             _cell(r, first) + (f" ({r[f'{first} rank']:g})" if pd.notna(r.get(f"{first} rank")) else ""),
             _diff_cell(r, first, board.reference)) for _, r in board.table.iterrows()]
    head = ("configuration", "runs", f"{first} ({better(first)} is better)", f"Δ vs {board.reference}")
    w_runs = max(len(head[1]), *(len(r[1]) for r in rows)) if rows else len(head[1])
    w_val = max(len(head[2]), *(len(r[2]) for r in rows)) if rows else len(head[2])
    w_lab = max(12, min(max(len(head[0]), *(len(r[0]) for r in rows)) if rows else 12, width // 3))

    def line(c: tuple[str, ...]) -> str:
        lab = c[0] if len(c[0]) <= w_lab else c[0][: w_lab - 1] + "…"
        text = f"{lab:<{w_lab}} {c[1]:>{w_runs}} {c[2]:<{w_val}}  {c[3]}"
        return text if len(text) <= width else text[: width - 1] + "…"
    return "\n".join(line(c) for c in [head, *rows])


def to_markdown(board: Board, metrics: Sequence[str] | None = None) -> str:
    """The board as Markdown: estimate [95 % interval] (rank) per metric, then the paired differences
    with the reference (Holm-corrected p) for the first metric."""
    ms = list(metrics or board.metrics)
    first = ms[0]
    head = ["configuration", "runs"] + [f"{m} ({better(m)} is better)" for m in ms] + \
           [f"Δ {first} vs {board.reference}"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for _, r in board.table.iterrows():
        cells = [_cell(r, m) + (f" ({r[f'{m} rank']:g})" if pd.notna(r.get(f"{m} rank")) and pd.notna(r.get(m))
                                else "") for m in ms]
        lines.append(f"| {r['label']} | {int(r['n_runs'])} | " + " | ".join(cells) + " | "
                     + _diff_cell(r, first, board.reference) + " |")
    return "\n".join(lines)
