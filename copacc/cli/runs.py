"""Runs left RUNNING: list them with whether their process still lives, and end the dead ones KILLED.

Usage::

    python -m copacc.cli.runs                              # every RUNNING run of the store, alive or not
    python -m copacc.cli.runs --experiment zoo --mark-killed   # end those whose process is gone KILLED

A run whose process was killed with ``kill -9`` (or died with its machine, or ran out of memory) can
end nothing: MLflow shows it RUNNING forever. Every copacc run carries the tag ``copacc.process``
(host, boot, pid, process start; :mod:`copacc.tracking.lifecycle`); on the machine that ran it this
command tells whether that process still exists. ``--mark-killed`` ends the dead ones ``KILLED`` with
the reason in their ``error`` tag (and their logged models still PENDING as FAILED). Runs of another
machine are listed as ``unknown`` and never marked.
"""

from __future__ import annotations

import argparse
import logging
import sys

import pandas as pd

__all__ = ["main"]

_log = logging.getLogger("copacc.runs")


def main(argv: list[str] | None = None) -> pd.DataFrame:
    """Command line (see module docstring); returns the table of RUNNING runs (after marking)."""
    ap = argparse.ArgumentParser(description="List RUNNING runs whose process is gone; end them KILLED.")
    ap.add_argument("--experiment", nargs="+", default=None, help="MLflow experiment(s) (default: all)")
    ap.add_argument("--mark-killed", action="store_true", help="end the runs whose process is gone KILLED")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from copacc import tracking
    try:
        runs = tracking.stale_runs(args.experiment)
    except ValueError as err:
        sys.exit(f"runs: {err}")
    state = runs["alive"].map({True: "alive", False: "process gone"}).fillna("unknown (other machine)")
    for r, s in zip(runs.itertuples(), state):
        print(f"RUNNING {r.run_id} {r.experiment}/{r.run_name} since {r.start_time:%Y-%m-%d %H:%M:%S} — {s}")
    dead = runs.loc[runs["alive"].eq(False), "run_id"].tolist()
    if args.mark_killed and dead:
        tracking.mark_killed(dead, "its process ended without ending the run (found by copacc.cli.runs)")
        print(f"marked {len(dead)} run(s) KILLED")
    elif dead:
        print(f"{len(dead)} run(s) whose process is gone: --mark-killed ends them KILLED")
    if runs.empty:
        print(f"no RUNNING run in the store {tracking.store_label()}")
    return runs


if __name__ == "__main__":
    main()
