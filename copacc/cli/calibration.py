"""How well calibrated are the predictive distributions? Run the calibration board and write its page.

Usage::

    python -m copacc.cli.calibration                 # sweep (reusing finished runs), then docs/calibration.md + README
    python -m copacc.cli.calibration --no-sweep      # only rewrite the pages from the store
    python -m copacc.cli.calibration --seeds 0,1,2   # more data sets (twin seeds)

The paper pipeline and every end-to-end baseline under ``protocol=cv`` on the default twin, into the
MLflow experiment ``calibration``; see :mod:`copacc.run.calibration` (the task) and :mod:`copacc.report.calibration` (the page).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from copacc.cli._pages import sweep_page_parser

__all__ = ["main"]


def main(argv: list[str] | None = None) -> Path:
    """Command line (see module docstring); returns the page written."""
    ap = sweep_page_parser("Score the predictive distributions and write docs/calibration.md.")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    log = logging.getLogger("copacc.calibration")
    from copacc.report.calibration import write_calibration
    from copacc.run.calibration import run_calibration
    t = time.perf_counter()
    sweep_s = None if args.no_sweep else run_calibration(seeds=args.seeds, extra=args.overrides)
    out = write_calibration(args.docs, args.readme, command_s=sweep_s)
    log.info("written %s (figure and tables in %s) in %.0f s", out, args.docs / "calibration", time.perf_counter() - t)
    return out


if __name__ == "__main__":
    main()
