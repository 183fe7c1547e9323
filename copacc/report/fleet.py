"""``make fleet``'s page: docs/fleet.md and the README's fleet block, written from a fleet run.

:func:`write_fleet_page` reads the newest FINISHED fleet parent run of the experiment (or the one
given) from the MLflow store — its tables ``learning_curve.csv`` and ``fleet_drivers.csv``, its
figure, params and tags — and writes ``docs/fleet.md`` (the learning curve with its intervals, the
break-even, the personal / population / prior comparison on every metric, the failures and skips,
how to reproduce it) and the block between ``<!-- fleet:headline -->`` markers in the README. Every
number is what that run measured.

Examples
--------
>>> ci(0.1234, 0.1, 0.15)
'0.123 [0.100, 0.150]'
"""

from __future__ import annotations

import logging
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from copacc.report.blocks import headline_markers

__all__ = ["write_fleet_page", "ci", "comparison_table", "FLEET_COMMAND"]

_log = logging.getLogger("copacc.fleet")
_START, _END = headline_markers("fleet")
#: the command `make fleet` runs (the README cites it)
FLEET_COMMAND = "python -m copacc.cli.fleet experiment=fleet"


def ci(m: float, lo: float, hi: float, fmt: str = "{:.3f}") -> str:
    """``mean [low, high]``."""
    if not np.isfinite(m):
        return "–"
    return f"{fmt.format(m)} [{fmt.format(lo)}, {fmt.format(hi)}]"


def comparison_table(rows: pd.DataFrame, metrics: list[str], n_boot: int, seed: int) -> pd.DataFrame:
    """Mean over drivers of every metric for the three variants at size ``all`` (population: its only
    row), each with its bootstrap interval over drivers, and the paired difference personal − population
    and prior − population."""
    from copacc.evaluate.statistics import bootstrap_ci, paired_comparison
    sel = {"personal": rows[(rows["variant"] == "personal") & (rows["size"] == "all")],
           "population": rows[rows["variant"] == "population"],
           "prior": rows[(rows["variant"] == "prior") & (rows["size"] == "all")]}
    out = []
    for m in metrics:
        rec = {"metric": m}
        vals = {v: g.set_index("driver")[m].dropna() for v, g in sel.items()}
        for v, x in vals.items():
            if len(x) >= 2:
                b = bootstrap_ci(x.to_numpy(), n_boot=n_boot, random_state=seed)
                rec[v] = ci(b.estimate, b.low, b.high, "{:.4g}")
        for v in ("personal", "prior"):
            common = vals[v].index.intersection(vals["population"].index)
            if len(common) >= 2:
                p = paired_comparison(vals[v].loc[common].to_numpy(), vals["population"].loc[common].to_numpy(),
                                      n_boot=n_boot, random_state=seed)
                rec[f"{v} − population"] = ci(p.mean_diff, p.low, p.high, "{:+.3g}")
        out.append(rec)
    return pd.DataFrame(out)


def _latest(experiment: str) -> pd.Series:
    """The newest FINISHED parent run of ``experiment`` (an error naming the command when there is none)."""
    from copacc import tracking
    runs = tracking.runs_frame(experiment)
    if runs.empty:
        raise ValueError(f"no runs in MLflow experiment {experiment!r} (store {tracking.store_label()}): "
                         f"run `{FLEET_COMMAND}` first")
    par = "tags.mlflow.parentRunId"
    parents = runs[(runs["status"] == "FINISHED") & (runs[par].isna() if par in runs else True)]
    if parents.empty:
        raise ValueError(f"no FINISHED fleet run in experiment {experiment!r}")
    return parents.sort_values("start_time").iloc[-1]


def _param(run: pd.Series, key: str) -> object:
    """The run's param ``key`` (``""`` when it has none, or the store's frame holds NaN for it)."""
    v = run.get(f"params.{key}", "")
    return "" if isinstance(v, float) and np.isnan(v) else v


def _tag(run: pd.Series, key: str) -> object:
    """The run's tag ``key`` (``""`` when it has none, or the store's frame holds NaN for it)."""
    v = run.get(f"tags.{key}", "")
    return "" if isinstance(v, float) and np.isnan(v) else v


def _select_run(experiment: str, run_id: str | None) -> pd.Series:
    """The run ``run_id`` of ``experiment``, or its newest FINISHED fleet parent run."""
    from copacc import tracking
    runs = tracking.runs_frame(experiment)
    return runs[runs["run_id"] == run_id].iloc[0] if run_id else _latest(experiment)


def _fetch_artifacts(rid: str, figdir: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Download the run's learning curve and per-driver table; copy its figures into ``figdir`` (made afresh)."""
    from copacc import tracking
    if figdir.exists():
        shutil.rmtree(figdir)
    figdir.mkdir(parents=True)
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        curve = pd.read_csv(tracking.download_artifact(rid, "tables/learning_curve.csv", t / "a"), dtype={"size": str})
        rows = pd.read_csv(tracking.download_artifact(rid, "tables/fleet_drivers.csv", t / "b"), dtype={"size": str},
                           keep_default_na=False, na_values=[""])
        for name in ("learning_curve.png", "learning_curve.svg"):
            shutil.copy(tracking.download_artifact(rid, f"figures/{name}", t / "c"), figdir / name)
    return curve, rows


def _model_label(run: pd.Series) -> str:
    """The configuration label, with the stages of a hybrid named (the label names only the family)."""
    label = _tag(run, "config_label")
    parts = [str(_param(run, f"model.{slot}.class")).rsplit(".", 1)[-1]
             for slot in ("clusterer", "k_selection", "classifier", "decoder")]
    if all(x and x != "nan" for x in parts):
        label = f"{label}: {', '.join(parts)}"
    return label


def _data_text(run: pd.Series) -> str:
    """What the run's time went to in getting its data, in words."""
    data_secs = float(run.get("metrics.time/data_s", float("nan")))
    return ("the twin and its EventSet loaded, resumed or built within it" if not np.isfinite(data_secs) else
            f"of which {data_secs:.0f} s to get the data set and its EventSet (from the cache, or built)")


def _median_n(curve: pd.DataFrame, variant: str, size: str) -> str:
    """The median number of training events of ``variant`` at ``size`` (``?`` when the curve has no such row)."""
    r = curve[(curve["variant"] == variant) & (curve["size"] == size)]
    return f"{r['n_train'].iloc[0]:.0f}" if len(r) else "?"


def _break_even_text(curve: pd.DataFrame, variant: str, size: str) -> str:
    """Where ``variant`` beats the population model (its break-even ``size``), or that it never does."""
    if size in ("", "None"):
        r = curve[(curve["variant"] == variant) & (curve["size"] == "all")]
        d = "" if r.empty else (f"; with all of them, Δ = "
                                f"{ci(r['diff'].iloc[0], r['diff_low'].iloc[0], r['diff_high'].iloc[0], '{:+.4f}')}")
        return (f"the {variant} model does not beat the population model (with its whole interval) at any size, "
                f"up to all of the driver's training events (median {_median_n(curve, variant, 'all')}{d})")
    return (f"the {variant} model beats the population model from size **{size}** "
            f"(median {_median_n(curve, variant, size)} training events)")


def _curve_lines(curve: pd.DataFrame) -> list[str]:
    """The Markdown table of the learning curve (the population, which does not depend on n, in one row)."""
    lines = ["| variant | size | median n | drivers | mean [95 % CI] | Δ vs population [95 % CI] | p (Wilcoxon) |",
             "|---|---|---|---|---|---|---|"]
    first_pop = curve.index[curve["variant"] == "population"].min()
    for i, r in curve.iterrows():
        if r["variant"] == "population":
            if i != first_pop:
                continue                                 # the population does not depend on n: one row
            r = r.copy()
            r["size"], r["n_train"] = "any", float("nan")
        d = "" if r["variant"] == "population" else ci(r["diff"], r["diff_low"], r["diff_high"], "{:+.4f}")
        pv = "" if r["variant"] == "population" or not np.isfinite(r["p_value"]) else f"{r['p_value']:.2g}"
        lines.append(f"| {r['variant']} | {r['size']} | {r['n_train']:.0f} | {r['n_drivers']} | "
                     f"{ci(r['mean'], r['low'], r['high'], '{:.4f}')} | {d} | {pv} |".replace("| nan |", "| – |"))
    return lines


def _failures_text(rows: pd.DataFrame) -> str:
    """The paragraph on the personal fits that could not be made (empty when every fit was made)."""
    err = rows["error"].astype(object).where(rows["error"].notna(), "")      # read back: "" comes back as NaN
    fails = rows[(rows["variant"] == "personal") & (err != "")]
    if fails.empty:
        return ""
    return ("\nPersonal fits that could not be made (counted as missing at that size, not as errors of the "
            "model): " + ", ".join(f"size {s}: {len(g)} driver(s) ({g['error'].iloc[0].split(':')[0]})"
                                   for s, g in fails.groupby("size")) + ".\n")


def _on_all_text(comp: pd.DataFrame, metric: str) -> str:
    """The sentence on the same metric over all held-out events (empty when ``metric`` is already over all)."""
    other = metric.replace("/override/", "/all/")
    if other == metric or other not in set(comp["metric"]):
        return ""
    r = comp.set_index("metric").loc[other]
    return (f" Over all held-out events (`{other}`, manual drives too): personal − population "
            f"{r.get('personal − population', '–')}, prior − population {r.get('prior − population', '–')}.")


def _headline(run: pd.Series, curve: pd.DataFrame, comp: pd.DataFrame, label: str, command: str) -> str:
    """The README's headline sentence: the break-evens, the metric over all events, the run that measured them."""
    metric, seed = str(_param(run, "fleet.metric")), int(_param(run, "seed") or 0)
    secs = float(run.get("metrics.time/fleet_s", float("nan")))
    be_p, be_q = _tag(run, "break_even_personal"), _tag(run, "break_even_prior")
    return (f"On the twin's fleet of {_tag(run, 'n_drivers')} drivers ({label}, seed {seed}), scored by `{metric}` "
            f"on each driver's held-out events: {_break_even_text(curve, 'personal', be_p)}; "
            f"{_break_even_text(curve, 'prior', be_q)}.{_on_all_text(comp, metric)} "
            f"Measured by `{command}` (then `python -m copacc.cli.fleet_page`); "
            f"MLflow run `{str(run['run_id'])[:8]}`, {secs:.0f} s on this 2-core machine. "
            f"Details: [docs/fleet.md](docs/fleet.md).")


def _comparison_lines(comp: pd.DataFrame) -> list[str]:
    """The Markdown table of the personal / population / prior comparison on every metric."""
    cols = ["metric", "personal", "population", "prior", "personal − population", "prior − population"]
    lines = ["| metric | personal (all events) | population | prior (all events) | personal − population | prior − population |",
             "|---|---|---|---|---|---|"]
    for _, r in comp.iterrows():
        lines.append("| " + " | ".join(str(r.get(c, "–")) if pd.notna(r.get(c, None)) else "–" for c in cols) + " |")
    return lines


def _page(run: pd.Series, headline: str, label: str, command: str, n_boot: int, curve_md: list[str], fail_txt: str,
          comp_md: list[str]) -> str:
    """The text of docs/fleet.md."""
    p = lambda k: _param(run, k)
    tg = lambda k: _tag(run, k)
    secs = float(run.get("metrics.time/fleet_s", float("nan")))
    return f"""# A fleet of drivers: personal, population and prior models

<!-- generated by python -m copacc.cli.fleet_page from MLflow run {run['run_id']}; do not edit by hand -->

{headline.replace("(docs/fleet.md)", "(fleet.md)").replace(" Details: [docs/fleet.md](fleet.md).", "")}

**What is compared.** Every driver's training-mode events (`protocol.train_modes`) are split into a
seeded training order and held-out test events (share `fleet.test_size` = {p('fleet.test_size')},
stratified by mode). Each driver is then served three ways, all scored on the same test events:

* **personal** — the model (`{label}`) fitted on the driver's own first *n* training events;
* **population** — the same model fitted on the drivers of the other {p('fleet.population_folds')} − 1
  folds: it never saw this driver (a new driver's cold start);
* **prior** — the population's prediction plus the driver's mean residual profile shrunk by partial
  pooling, `w(n) = n τ² / (n τ² + σ²)` per profile point, σ² and τ² estimated over the fleet's
  training residuals (Gelman & Hill 2007, ch. 12; Efron & Morris 1975).

Intervals are percentile bootstraps over drivers ({n_boot} resamples); Δ is the mean per-driver
difference to the population model with its bootstrap interval. The break-even is the smallest size
whose whole interval of Δ is below zero.

![learning curve](fleet/learning_curve.png)

## Learning curve: `{p('fleet.metric')}`

{chr(10).join(curve_md)}
{fail_txt}
## Personal vs population vs prior, every metric (size all)

{chr(10).join(comp_md)}

## The job

* drivers: {tg('n_drivers')} ({tg('n_computed')} computed in the run, {tg('n_reused')} reused from the task store,
  {tg('n_failed')} failed{': ' + tg('failed_drivers') if tg('failed_drivers') else ''}, {tg('n_skipped')} skipped);
* engine: `{tg('engine')}` ({p('engine.n_workers')} workers), {secs:.0f} s end to end, {_data_text(run)};
* EventSet fingerprint `{tg('dataset_fingerprint')[:16]}`, commit `{tg('git_commit')[:10]}`;
* tables: [learning_curve.csv](fleet/learning_curve.csv), [comparison.csv](fleet/comparison.csv); per driver:
  the run's `tables/fleet_drivers.csv` and its child runs in MLflow.

Reproduce: `{command}` (the 100-driver twin is simulated into the cache the first time), then
`python -m copacc.cli.fleet_page` — or `make fleet` for both.
"""


def _write_readme_block(readme: Path | None, headline: str, curve_md: list[str], page: Path) -> None:
    """Replace the README's fleet block by the headline and the learning curve (a warning if it has none)."""
    from copacc.report.blocks import relink, replace_block
    if readme is None or not Path(readme).is_file():
        return
    text = Path(readme).read_text()
    if _START in text:
        block = relink(f"{headline}\n\n" + "\n".join(curve_md) + "\n", Path(readme))
        Path(readme).write_text(replace_block(text, "\n" + block, _START, _END))
    else:
        _log.warning("%s has no %s block: only %s written", readme, _START, page)


def write_fleet_page(docs: Path = Path("docs"), readme: Path | None = Path("docs/findings.md"),
                     experiment: str = "fleet", run_id: str | None = None) -> Path:
    """Write ``docs/fleet.md``, ``docs/fleet/`` (figure, tables) and the README block from a fleet run."""
    from copacc.evaluate.metrics import PROFILE_METRICS
    run = _select_run(experiment, run_id)
    figdir = Path(docs) / "fleet"
    curve, rows = _fetch_artifacts(str(run["run_id"]), figdir)
    seed = int(_param(run, "seed") or 0)
    n_boot = int(_param(run, "fleet.n_boot") or 2000)
    curve.to_csv(figdir / "learning_curve.csv", index=False)
    comp = comparison_table(rows, [f"test/{s}/{m}" for s in ("override", "all") for m in PROFILE_METRICS],
                            n_boot, seed)
    comp.to_csv(figdir / "comparison.csv", index=False)
    label = _model_label(run)
    command = _tag(run, "command") or FLEET_COMMAND
    headline = _headline(run, curve, comp, label, command)
    curve_md = _curve_lines(curve)
    out = Path(docs) / "fleet.md"
    out.write_text(_page(run, headline, label, command, n_boot, curve_md, _failures_text(rows), _comparison_lines(comp)))
    _write_readme_block(readme, headline, curve_md, out)
    return out
