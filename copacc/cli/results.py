"""``make results``: run the default leaderboard (or reuse its finished runs) and write the results page.

Usage::

    python -m copacc.cli.results                 # sweep (reusing finished runs), then docs/results.md + README
    python -m copacc.cli.results --no-sweep      # only rewrite the pages from the store
    python -m copacc.cli.results --seeds 0,1,2   # more data sets (twin seeds)

See :mod:`copacc.run.results` (the task) and :mod:`copacc.report.results` (the page).
"""

from __future__ import annotations

import logging
from pathlib import Path

from copacc.cli._pages import sweep_page_parser

__all__ = ["main"]


def main(argv: list[str] | None = None) -> Path:
    """Command line (see module docstring); returns the results page."""
    ap = sweep_page_parser("Run the default leaderboard and write docs/results.md.", headline=Path("README.md"))
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from copacc.report.results import write_results
    from copacc.run.results import run_default_sweep
    if not args.no_sweep:
        run_default_sweep(seeds=args.seeds, extra=args.overrides)
    out = write_results(args.docs, args.readme)
    logging.getLogger("copacc.results").info("written %s (figures in %s)", out, args.docs / "results")
    return out


if __name__ == "__main__":
    main()
