"""Pruning of a search's trials: the training loop's reports go to the trial, which may be pruned.

The training loops of copacc report ``(epoch, value)`` through :func:`copacc.zoo.monitor.report`;
a search installs a :class:`PruningReporter` with :func:`copacc.zoo.monitor.monitoring` around each
trial, so the Optuna pruner built by :func:`make_pruner` (from the ``hparams_search.pruner``
config) can stop an unpromising trial.

Examples
--------
>>> type(make_pruner({"_target_": "optuna.pruners.MedianPruner", "n_startup_trials": 5})).__name__
'MedianPruner'
>>> type(make_pruner(None)).__name__
'NopPruner'
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import optuna
from hydra.utils import instantiate

from copacc.search.space import NODE, SearchConfigError

__all__ = ["PruningReporter", "TrialPrunedKilled", "make_pruner"]


class TrialPrunedKilled(optuna.TrialPruned):
    """``optuna.TrialPruned`` whose MLflow run ends KILLED (with the tag ``error``), not FAILED: a
    pruned trial did nothing wrong, the pruner stopped it."""

    run_status = "KILLED"


class PruningReporter:
    """The :func:`copacc.zoo.monitor.monitoring` callback of a trial: report, then maybe prune.

    Each ``(epoch, value)`` report of the training loop goes to ``trial.report(value, step)``;
    when the pruner says so (``trial.should_prune()``) it raises :class:`optuna.TrialPruned`,
    which the training loop lets through and the search records as a PRUNED trial. Steps are
    the epochs; if the run fits a second iterative model (epochs start again), its steps continue
    after the last step seen, so steps never repeat. The value reported is the *best so far* of
    the current fit (lowest validation loss): what the trial would end with if it stopped now —
    the decoders keep their best epoch — so a noisy epoch does not get a promising trial pruned.
    The training loops report losses (lower is better): use pruning with ``direction: minimize``.

    Parameters
    ----------
    trial : optuna.trial.BaseTrial

    Examples
    --------
    >>> study = optuna.create_study(pruner=optuna.pruners.ThresholdPruner(upper=1.0))
    >>> rep = PruningReporter(study.ask())
    >>> rep(1, 0.5); rep(2, 2.0)          # best so far stays 0.5: not pruned
    >>> PruningReporter(study.ask())(1, 2.0)
    Traceback (most recent call last):
    ...
    copacc.search.pruning.TrialPrunedKilled: pruned at step 1 (value 2)
    """

    def __init__(self, trial: optuna.trial.BaseTrial) -> None:
        self.trial = trial
        self.last_step: int | None = None
        self._offset = 0
        self._last_raw: int | None = None
        self._best = float("inf")

    def __call__(self, step: int, value: float) -> None:
        step = int(step)
        if self._last_raw is not None and step <= self._last_raw:   # a new fit: epochs start again
            self._offset = (self.last_step or 0) + 1 - step
            self._best = float("inf")
        self._last_raw = step
        self.last_step = self._offset + step
        self._best = min(self._best, float(value))
        self.trial.report(self._best, self.last_step)
        if self.trial.should_prune():
            raise TrialPrunedKilled(f"pruned at step {self.last_step} (value {value:.4g})")


def make_pruner(pcfg: Mapping[str, Any] | None) -> optuna.pruners.BasePruner:
    """The pruner of the ``hparams_search.pruner`` node (a ``_target_`` config; empty: no pruning).

    Raises
    ------
    SearchConfigError
        When the config cannot be instantiated.
    """
    if not pcfg:
        return optuna.pruners.NopPruner()
    try:
        return instantiate(pcfg)
    except Exception as err:
        raise SearchConfigError(f"{NODE}.pruner: cannot instantiate {pcfg}: {err}") from err
