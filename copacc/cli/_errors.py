"""How the Hydra apps end on bad input: the message, logged, and exit status 2 (no traceback).

Examples
--------
>>> import logging
>>> try:
...     with exit_on_bad_input(logging.getLogger("demo")):
...         raise ValueError("config key 'seed': expected an integer >= 0")
... except SystemExit as e:
...     e.code
2
"""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Iterator

from copacc.data.twin.config import TwinConfigError

__all__ = ["exit_on_bad_input"]


@contextlib.contextmanager
def exit_on_bad_input(log: logging.Logger) -> Iterator[None]:
    """Turn a bad twin config, a missing file or a bad value into a logged error and exit status 2."""
    try:
        yield
    except TwinConfigError as err:
        log.error("invalid twin configuration: %s", err)
        sys.exit(2)
    except (FileNotFoundError, ValueError) as err:
        log.error("%s", err)
        sys.exit(2)
