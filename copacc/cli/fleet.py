"""Hydra app: personal, population and population-prior models for every driver of a fleet.

Usage::

    python -m copacc.cli.fleet experiment=fleet                 # the twin's 100-driver fleet
    python -m copacc.cli.fleet experiment=fleet engine=serial   # every task in this process
    python -m copacc.cli.fleet experiment=fleet engine.address=tcp://scheduler:8786   # a Dask cluster
    python -m copacc.cli.fleet logs=/data/fleet/logs trips=/data/fleet/trips.csv  # real logs, driver column

A thin wrapper over :func:`copacc.run.fleet.run_fleet`: prints the learning curve (mean over drivers
of ``fleet.metric`` per variant and training size, with its interval and the paired difference to
the population model) and the break-even size. Returns the personal model's mean ``fleet.metric``
on all training events.
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from copacc.cli._errors import exit_on_bad_input
from copacc.paths import HYDRA_CONFIG_PATH

__all__ = ["main"]

_log = logging.getLogger("copacc.fleet")


def _report(out: object, metric: str) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    tab = Table(title=f"learning curve: {metric}, mean over drivers [95 % interval]; Δ = variant − population")
    for c in ("variant", "size", "median n", "drivers", "mean", "Δ vs population"):
        tab.add_column(c, justify="right")
    for _, r in out.curve.iterrows():
        d = "" if r["variant"] == "population" or r["diff"] != r["diff"] else \
            f"{r['diff']:+.4f} [{r['diff_low']:+.4f}, {r['diff_high']:+.4f}]"
        m = "" if r["mean"] != r["mean"] else f"{r['mean']:.4f} [{r['low']:.4f}, {r['high']:.4f}]"
        tab.add_row(r["variant"], r["size"], f"{r['n_train']:.0f}", str(r["n_drivers"]), m, d)
    con.print(tab)
    con.print(f"break-even (personal beats population, whole interval): {out.break_even['personal']}; "
              f"prior: {out.break_even['prior']}")
    con.print(f"{len(out.computed)} driver(s) computed, {len(out.reused)} reused, {len(out.failed)} failed, "
              f"{len(out.skipped)} skipped; MLflow run {out.run_id}; {out.seconds:.0f} s")


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="fleet")
def main(cfg: DictConfig) -> float:
    """Entry point (``copacc-fleet`` / ``python -m copacc.cli.fleet``)."""
    from copacc.run.fleet import run_fleet
    with exit_on_bad_input(_log):
        out = run_fleet(cfg)
    _report(out, str(cfg.fleet.metric))
    g = out.rows[(out.rows["variant"] == "personal") & (out.rows["size"] == "all")]
    return float(g[str(cfg.fleet.metric)].mean()) if len(g) else float("nan")


if __name__ == "__main__":
    main()
