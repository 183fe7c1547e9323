"""Thin Hydra entry points of copacc (build from config, run, report).

Importing the package quietens third-party set-up chatter on the console (:mod:`copacc.cli.quiet`).
"""

from copacc.cli.quiet import quiet_third_party as _quiet_third_party

__all__: list[str] = []

_quiet_third_party()
