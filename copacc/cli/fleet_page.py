"""Write docs/fleet.md and the README's fleet block from the newest fleet run (or ``--run-id``).

Usage::

    python -m copacc.cli.fleet_page                 # newest FINISHED run of the experiment `fleet`
    python -m copacc.cli.fleet_page --run-id <id>   # that run

See :mod:`copacc.report.fleet`; the run comes from ``python -m copacc.cli.fleet experiment=fleet``.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

__all__ = ["main"]


def main(argv: list[str] | None = None) -> Path:
    """Command line (see module docstring); returns the page written."""
    ap = argparse.ArgumentParser(description="Write docs/fleet.md and the README's fleet block from a fleet run.")
    ap.add_argument("--run-id", default=None, help="the fleet run (default: the newest FINISHED one)")
    ap.add_argument("--experiment", default="fleet")
    ap.add_argument("--docs", type=Path, default=Path("docs"))
    ap.add_argument("--readme", type=Path, default=Path("docs/findings.md"),
                    help="the file with the page's headline block (default: docs/findings.md)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    from copacc.report.fleet import write_fleet_page
    out = write_fleet_page(args.docs, args.readme, args.experiment, args.run_id)
    logging.getLogger("copacc.fleet").info("written %s", out)
    return out


if __name__ == "__main__":
    main()
