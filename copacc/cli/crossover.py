"""The crossover sweep and its page: when does the hybrid beat regression?

Usage::

    python -m copacc.cli.crossover               # sweep (reusing finished runs), then docs/crossover.md + README
    python -m copacc.cli.crossover --no-sweep    # only rewrite the page from the store
    python -m copacc.cli.crossover --seeds 0,1,2,3,4 --levels 0,0.3,0.6
    python -m copacc.cli.crossover --repair      # re-run the jobs of the newest sweep that did not finish,
                                                 # then write the page from the sweep and its repairs
    python -m copacc.cli.crossover --no-sweep --parent ID1,ID2   # the page from given sweeps (oldest first)

See :mod:`copacc.run.crossover` (the task) and :mod:`copacc.report.crossover` (the page).
"""

from __future__ import annotations

import logging
from pathlib import Path

from copacc.cli._pages import sweep_page_parser

__all__ = ["main"]


def main(argv: list[str] | None = None) -> Path:
    """Command line (see module docstring); returns the page written."""
    from copacc.report.crossover import write_crossover
    from copacc.run.crossover import LEVELS, SEEDS, repair_sweep, run_crossover
    ap = sweep_page_parser("Sweep the twin's latent intent and write docs/crossover.md.", seeds=SEEDS,
                           seeds_help="twin seeds (data sets) per level")
    ap.add_argument("--levels", default=",".join(map(str, LEVELS)),
                    help="values of twin.driver.intent_latent_sd, comma-separated")
    ap.add_argument("--repair", action="store_true",
                    help="re-run only the jobs of the newest sweep that did not finish, one single-job sweep each")
    ap.add_argument("--parent", default="latest",
                    help="with --no-sweep: the sweep(s) to read, comma-separated run ids, oldest first")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    log = logging.getLogger("copacc.crossover")
    parents = args.parent.split(",")
    if args.repair:
        parents = repair_sweep(parents[-1], extra=args.overrides)
    elif not args.no_sweep:
        levels = [float(v) for v in args.levels.split(",")]
        run_crossover(levels=levels, seeds=args.seeds, extra=args.overrides)
    page = write_crossover(args.docs, args.readme, parents=parents)
    log.info("written %s (figure and tables in %s)", page, args.docs / "crossover")
    return page


if __name__ == "__main__":
    main()
