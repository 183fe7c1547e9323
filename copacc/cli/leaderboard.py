"""Leaderboard: compare the runs of a sweep (or an experiment) on the same metrics, over seeds.

Usage::

    python -m copacc.cli.train --multirun model=hybrid,gpr,gmr,mlp,knn seed=0,1,2 experiment_name=zoo
    python -m copacc.cli.leaderboard --experiment zoo                  # the latest sweep of "zoo"
    python -m copacc.cli.leaderboard --experiment zoo --parent all     # every finished run of "zoo"

Runs are grouped by their *configuration without the seed* (the Hydra choices ``choice.*`` and
the job's overrides other than ``seed=``), each metric is averaged over the group's seeds
(mean ± SD, n), and groups are sorted by the first metric (lower is better for errors, higher for
Pearson r and accuracy), configurations with failed seeds last. Only FINISHED runs count; FAILED ones are listed below the table.
Runs of the same seed evaluated on different data sets (tag ``dataset_fingerprint``; each seed is
its own twin data set) are refused — their numbers are not comparable. A configuration with fewer
runs than the others (failed seeds) is marked ``(!)`` after its n. Writes ``leaderboard.csv``, ``leaderboard.md`` and ``leaderboard.png``
(the first metric per group with the seeds as dots) to ``--out``.

Examples
--------
>>> import pandas as pd
>>> runs = pd.DataFrame({"status": ["FINISHED"] * 4, "tags.dataset_fingerprint": ["f0", "f1"] * 2,
...                      "params.seed": ["0", "1"] * 2,
...                      "tags.job_overrides": ["model=a seed=0", "model=a seed=1", "model=b seed=0", "model=b seed=1"],
...                      "metrics.test/all/mse": [1.0, 3.0, 0.5, 0.7]})
>>> board(runs, ["test/all/mse"])[["config", "test/all/mse mean", "n"]].values.tolist()
[['model=b', 0.6, 2], ['model=a', 2.0, 2]]
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["board", "config_key", "main", "DEFAULT_METRICS"]

_log = logging.getLogger("copacc.leaderboard")

DEFAULT_METRICS = ("test/override/mse", "test/override/peak_accel_err", "test/override/dtw",
                   "test/override/pearson", "test/override/velocity_gained_err", "test/override/max_jerk_err",
                   "test/all/mse", "test/all/peak_accel_err", "test/all/accuracy")
_HIGHER_IS_BETTER = ("pearson", "accuracy", "f1", "precision", "recall", "ari")


def config_key(row: pd.Series) -> str:
    """The run's configuration without its seed: its sweep overrides, else its Hydra choices."""
    ov = row.get("tags.job_overrides")
    if isinstance(ov, str) and ov:
        parts = [p for p in ov.split() if not re.match(r"^(\+\+|\+)?seed=", p)]
        return " ".join(sorted(parts)) or "(defaults)"
    choices = {k[len("tags.choice."):]: v for k, v in row.items()
               if isinstance(k, str) and k.startswith("tags.choice.") and isinstance(v, str)}
    return " ".join(f"{k}={v}" for k, v in sorted(choices.items())) or str(row.get("tags.family", "?"))


def _distinct(keys: pd.Series) -> pd.Series:
    """Drop the overrides every run shares (e.g. ``experiment_name=...``): the rest tells them apart."""
    toks = [set(k.split()) for k in keys]
    common = set.intersection(*toks) if toks else set()
    if all(t == common for t in toks):
        return keys
    return pd.Series([" ".join(p for p in k.split() if p not in common) for k in keys], index=keys.index)


def board(runs: pd.DataFrame, metrics: list[str]) -> pd.DataFrame:
    """One row per configuration: mean, SD and n over its FINISHED runs, sorted by ``metrics[0]``."""
    ok = runs[runs["status"] == "FINISHED"].copy()
    if ok.empty:
        raise ValueError("no FINISHED run to compare")
    ok["config"] = _distinct(ok.apply(config_key, axis=1))
    if "tags.dataset_fingerprint" in ok:
        # runs of the same seed must have seen the same data set (each seed is its own twin data set)
        seed = ok["params.seed"] if "params.seed" in ok else pd.Series("?", index=ok.index)
        per_seed = ok.groupby(seed)["tags.dataset_fingerprint"].nunique()
        if (per_seed > 1).any():
            raise ValueError("runs with the same seed were evaluated on different data sets (tag "
                             f"dataset_fingerprint differs for seed(s) {per_seed[per_seed > 1].index.tolist()}); "
                             "compare runs on the same data — pick one sweep (--parent)")
    rows = []
    for cfg, g in ok.groupby("config", sort=False):
        r: dict[str, object] = {"config": cfg, "n": len(g)}
        for m in metrics:
            v = g.get(f"metrics.{m}", pd.Series(dtype=float)).astype(float).dropna()
            r[f"{m} mean"] = float(v.mean()) if len(v) else np.nan
            r[f"{m} sd"] = float(v.std(ddof=1)) if len(v) > 1 else np.nan
        rows.append(r)
    out = pd.DataFrame(rows)
    out["complete"] = out["n"] == out["n"].max()     # False: some of its runs failed (listed by main)
    first = f"{metrics[0]} mean"
    asc = not any(h in metrics[0] for h in _HIGHER_IS_BETTER)
    # configurations with failed seeds go last: their mean is over other seeds than the rest's
    out = out.sort_values(first, ascending=asc, na_position="last")
    return out.sort_values("complete", ascending=False, kind="stable", ignore_index=True)


def _markdown(tab: pd.DataFrame, metrics: list[str]) -> str:
    head = "| configuration | n | " + " | ".join(metrics) + " |"
    lines = [head, "|" + "---|" * (2 + len(metrics))]
    for _, r in tab.iterrows():
        cells = []
        for m in metrics:
            mu, sd = r[f"{m} mean"], r[f"{m} sd"]
            cells.append("–" if pd.isna(mu) else (f"{mu:.4g}" if pd.isna(sd) else f"{mu:.4g} ± {sd:.2g}"))
        n = f"{r['n']}" if r["complete"] else f"{r['n']} (!)"
        lines.append(f"| {r['config']} | {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _figure(runs: pd.DataFrame, tab: pd.DataFrame, metric: str, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ok = runs[runs["status"] == "FINISHED"].copy()
    ok["config"] = _distinct(ok.apply(config_key, axis=1))
    fig, ax = plt.subplots(figsize=(7, 0.45 * len(tab) + 1.2))
    for i, cfg in enumerate(tab["config"]):
        v = ok.loc[ok["config"] == cfg, f"metrics.{metric}"].astype(float)
        ax.barh(i, v.mean(), color="tab:blue", alpha=0.5)
        ax.plot(v, np.full(len(v), i), "k.", ms=5)
    ax.set_yticks(range(len(tab)), tab["config"], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel(f"{metric} (bars: mean over seeds; dots: seeds)")
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> pd.DataFrame:
    """Command line (see module docstring); returns the table."""
    ap = argparse.ArgumentParser(description="Compare the runs of a sweep over seeds.")
    ap.add_argument("--experiment", required=True, help="MLflow experiment (experiment_name of the runs)")
    ap.add_argument("--parent", default="latest",
                    help="parent run id of a sweep, 'latest' (default: the newest sweep) or 'all'")
    ap.add_argument("--metrics", nargs="+", default=list(DEFAULT_METRICS))
    ap.add_argument("--out", type=Path, default=Path("outputs/leaderboard"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from copacc import tracking
    runs = tracking.runs_frame(args.experiment)
    if runs.empty:
        sys.exit(f"leaderboard: no runs in MLflow experiment {args.experiment!r} (store {tracking.store_dir()})")
    has_parent = "tags.mlflow.parentRunId" in runs
    if args.parent == "latest":
        sweeps = runs[runs.get("tags.sweep", pd.Series(index=runs.index, dtype=object)).notna()] \
            if "tags.sweep" in runs else runs.iloc[0:0]
        if sweeps.empty:
            sys.exit(f"leaderboard: experiment {args.experiment!r} has no sweep; use --parent all or an id")
        parent = sweeps.sort_values("start_time").iloc[-1]["run_id"]
        runs = runs[runs["tags.mlflow.parentRunId"] == parent] if has_parent else runs.iloc[0:0]
        _log.info("sweep %s: %d jobs", parent, len(runs))
    elif args.parent != "all":
        runs = runs[runs["tags.mlflow.parentRunId"] == args.parent] if has_parent else runs.iloc[0:0]
    else:
        runs = runs[runs.get("tags.sweep", pd.Series(index=runs.index, dtype=object)).isna()] \
            if "tags.sweep" in runs else runs
    tab = board(runs, args.metrics)
    args.out.mkdir(parents=True, exist_ok=True)
    tab.to_csv(args.out / "leaderboard.csv", index=False)
    md = _markdown(tab, args.metrics)
    (args.out / "leaderboard.md").write_text(md + "\n")
    _figure(runs, tab, args.metrics[0], args.out / "leaderboard.png")
    print(md)
    failed = runs[runs["status"] == "FAILED"]
    for _, r in failed.iterrows():
        print(f"FAILED: {config_key(r)} — {r.get('tags.error', '')}")
    print(f"\nwritten: {args.out}/leaderboard.{{csv,md,png}}")
    return tab


if __name__ == "__main__":
    main()
