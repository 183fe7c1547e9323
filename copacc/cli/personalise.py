"""``make personalise``: validation and closed loop on twin seeds 0-2, then docs/personalisation.md and the README block.

Usage::

    python -m copacc.cli.personalise                    # seeds 0,1,2 (the paper pipeline, MLP baseline)
    python -m copacc.cli.personalise --seeds 0,1,2,3,4 model=gpr
    python -m copacc.cli.personalise --no-run           # only rewrite the page from the store's newest runs

See :mod:`copacc.run.personalise` (the task) and :mod:`copacc.report.personalise` (the page).
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

__all__ = ["main"]


def main(argv: list[str] | None = None) -> Path:
    """Command line (see module docstring); returns the page written."""
    ap = argparse.ArgumentParser(description="Validation + closed loop over twin seeds; writes docs/personalisation.md.")
    ap.add_argument("--seeds", default="0,1,2", help="twin seeds, comma-separated (default: 0,1,2)")
    ap.add_argument("--no-run", action="store_true", help="do not run; use the newest runs of each seed in the store")
    ap.add_argument("--docs", type=Path, default=Path("docs"))
    ap.add_argument("--readme", type=Path, default=Path("docs/findings.md"),
                    help="the file with the page's headline block (default: docs/findings.md)")
    ap.add_argument("overrides", nargs="*", help="Hydra overrides for every run (e.g. model=gpr)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    import tempfile

    from copacc.report.personalise import write_report
    from copacc.run.personalise import from_store, run_seeds
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    if len(seeds) < 1:
        ap.error("--seeds: give at least one seed")
    if args.no_run:
        with tempfile.TemporaryDirectory() as tmp:
            page = write_report(from_store(seeds, figures=Path(tmp)), args.docs, args.readme)
    else:
        page = write_report(run_seeds(seeds, args.overrides), args.docs, args.readme)
    logging.getLogger("copacc.personalise").info("written %s", page)
    return page


if __name__ == "__main__":
    main()
