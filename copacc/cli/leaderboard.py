"""Leaderboard: compare the runs of a sweep (or an experiment) on the same events, with statistics.

Usage::

    python -m copacc.cli.train --multirun experiment=paper,baseline/gpr,baseline/ridge protocol=cv experiment_name=zoo
    python -m copacc.cli.leaderboard --experiment zoo                  # the latest sweep of "zoo"
    python -m copacc.cli.leaderboard --experiment zoo --parent all     # every finished training run of "zoo"
    python -m copacc.cli.leaderboard --experiment zoo --metrics test/override/mse test/override/corr
    python -m copacc.cli.leaderboard --experiment zoo --calibration    # CRPS, 90 % coverage and width, ...
    python -m copacc.cli.leaderboard --experiment zoo --champion       # + register the best as copacc-zoo@champion

Reads only the MLflow store (:mod:`copacc.run.leaderboard`); per configuration and metric: the
estimate with a 95 % bootstrap interval over events (stratified by data set), its rank, the paired
difference with the reference configuration (``--reference``, default ``paper``) with a Wilcoxon
p-value, Holm-corrected. Runs that did not finish are listed. Writes ``leaderboard.{csv,md,html}``
and figures to ``--out`` (default ``outputs/leaderboard/<experiment>-<sweep id>``) and, for a
sweep, logs them to its parent run (``--no-log`` not to). ``--calibration`` ranks the predictive
distributions instead (:data:`~copacc.evaluate.leaderboard.CALIBRATION_METRICS`: CRPS first, lower
is better; coverage nearest 0.90 is better); models without ``predict_dist`` have empty cells.
``--champion`` registers the model of the configuration ranked first (on the first metric, or
``--champion-metric``) as a new version of ``copacc-<experiment>`` and points the alias ``champion``
at it (:func:`copacc.run.champion.promote_champion`): ``models:/copacc-<experiment>@champion``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import pandas as pd

from copacc.run.leaderboard import CALIBRATION_METRICS, DEFAULT_METRICS

__all__ = ["main"]

_log = logging.getLogger("copacc.leaderboard")


def main(argv: list[str] | None = None) -> pd.DataFrame:
    """Command line (see module docstring); returns the table."""
    ap = argparse.ArgumentParser(description="Compare the runs of a sweep with intervals and paired tests.")
    ap.add_argument("--experiment", required=True, help="MLflow experiment (experiment_name of the runs)")
    ap.add_argument("--parent", default="latest",
                    help="parent run id of a sweep, 'latest' (default: the newest sweep) or 'all'")
    ap.add_argument("--metrics", nargs="+", default=None,
                    help=f"metrics to tabulate, the first orders the table (default: {' '.join(DEFAULT_METRICS)})")
    ap.add_argument("--calibration", action="store_true",
                    help=f"the predictive distributions' board: {' '.join(CALIBRATION_METRICS)}")
    ap.add_argument("--reference", default=None, help="label of the reference configuration (default: paper)")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-log", action="store_true", help="do not log the board to the sweep's parent run")
    ap.add_argument("--champion", action="store_true",
                    help="register the best configuration's model as copacc-<experiment>, alias 'champion'")
    ap.add_argument("--champion-metric", default=None, help="rank the champion on this metric (default: the first)")
    args = ap.parse_args(argv)
    if args.metrics is not None and args.calibration:
        ap.error("--metrics and --calibration are exclusive")
    metrics = args.metrics or list(CALIBRATION_METRICS if args.calibration else DEFAULT_METRICS)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from copacc.run.leaderboard import log_to_run, make_board, select_runs, write_board
    try:
        sel = select_runs(args.experiment, args.parent)
        board = make_board(sel, metrics, args.reference)
    except (ValueError, KeyError) as err:
        sys.exit(f"leaderboard: {err}")
    tag = sel.parent_run_id[:8] if sel.parent_run_id else "all"
    out = args.out or Path("outputs") / "leaderboard" / f"{args.experiment}-{tag}"
    write_board(board, sel, out, title=f"leaderboard: {args.experiment} ({tag})")
    from copacc.evaluate.leaderboard import to_console
    print(to_console(board))         # 100 columns; every metric and paired test: the written files
    for n in board.notes:
        print(f"note: {n}")
    for r in sel.not_finished.itertuples():
        print(f"NOT FINISHED ({r.status}): {r.label} {r.run_id} — {r.error}")
    if sel.parent_run_id and not args.no_log:
        log_to_run(board, out, sel.parent_run_id)
        print(f"logged to the sweep's parent run {sel.parent_run_id} (artifacts leaderboard/)")
    print(f"written: {out}/leaderboard.{{csv,md,html}} and {out}/figures/")
    if args.champion:
        from copacc.run.champion import promote_champion
        try:
            champ = promote_champion(board, sel, args.experiment, args.champion_metric)
        except ValueError as err:
            sys.exit(f"leaderboard: {err}")
        print(champ.line)
    return board.table


if __name__ == "__main__":
    main()
