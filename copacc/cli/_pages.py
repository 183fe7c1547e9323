"""The command line shared by the apps that run a sweep and write a generated page (results, calibration,
crossover): ``--no-sweep``, ``--seeds``, ``--docs``, ``--readme`` and Hydra overrides for every job.

Examples
--------
>>> a = sweep_page_parser("demo").parse_args(["--no-sweep", "model=gpr"])
>>> a.no_sweep, a.seeds, str(a.docs), a.overrides
(True, '0', 'docs', ['model=gpr'])
"""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["sweep_page_parser"]


def sweep_page_parser(description: str, seeds: str = "0",
                      seeds_help: str = "twin seeds (data sets), comma-separated",
                      headline: Path = Path("docs/findings.md")) -> argparse.ArgumentParser:
    """The shared arguments; an app adds its own with ``add_argument`` before parsing. ``headline``: the file
    whose headline block the page's verdict goes into (``--readme``; the results table: the README)."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--no-sweep", action="store_true", help="do not run the sweep; use the newest one in the store")
    ap.add_argument("--seeds", default=seeds, help=f"{seeds_help} (default: {seeds})")
    ap.add_argument("--docs", type=Path, default=Path("docs"))
    ap.add_argument("--readme", type=Path, default=headline,
                    help=f"the file with the page's headline block (default: {headline})")
    ap.add_argument("overrides", nargs="*", help="extra Hydra overrides for every job")
    return ap
