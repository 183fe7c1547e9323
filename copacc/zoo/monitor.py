"""Progress reports from iterative training loops (epochs), for pruning and progress display.

Iterative components (the CNN decoder, the torch MLP) call :func:`report` once per epoch with their
validation loss. Nothing happens unless a caller installed a callback with :func:`monitoring` — the
Optuna search (:mod:`copacc.cli.search`) installs one that reports to the trial and raises
``optuna.TrialPruned`` when the pruner says so. No estimator parameter is involved, so the
components stay ``get_params``-clean and picklable.

Examples
--------
>>> seen = []
>>> with monitoring(lambda step, value: seen.append((step, value))):
...     report(0, 1.5); report(1, 1.2)
>>> report(2, 1.0)          # no callback installed: ignored
>>> seen
[(0, 1.5), (1, 1.2)]
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from contextvars import ContextVar

__all__ = ["report", "monitoring"]

_CALLBACK: ContextVar[Callable[[int, float], None] | None] = ContextVar("copacc_monitor", default=None)


def report(step: int, value: float) -> None:
    """Report ``value`` (a validation loss) at ``step`` (an epoch) to the installed callback, if any."""
    cb = _CALLBACK.get()
    if cb is not None:
        cb(int(step), float(value))


@contextlib.contextmanager
def monitoring(callback: Callable[[int, float], None]) -> Iterator[None]:
    """Install ``callback(step, value)`` for the duration of the ``with`` block."""
    token = _CALLBACK.set(callback)
    try:
        yield
    finally:
        _CALLBACK.reset(token)
