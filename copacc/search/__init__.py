"""Hyper-parameter search with Optuna (>= 4) over any key of the training config.

The library behind the Hydra app :mod:`copacc.cli.search`
(``python -m copacc.cli.search hparams_search=<name> [overrides]``). One concept per module:

======================  ==========================================================================
:mod:`.space`           the search space: parse, sample, decode, write as Hydra overrides
:mod:`.config`          the ``hparams_search`` node, the base overrides, the trials' configs
:mod:`.sampler`         the per-trial seeded sampler (:class:`TrialSeededSampler`)
:mod:`.pruning`         the pruning callback of the training loops (:class:`PruningReporter`)
:mod:`.storage`         the persistent study: storage, heartbeats, stale trials, exclusive mode
:mod:`.records`         the MLflow record: parent run per study, child run per trial
:mod:`.best`            the best trial as an experiment file (:func:`best_experiment_yaml`)
:mod:`.runner`          the trial loop and its stop conditions (:func:`run_search`)
======================  ==========================================================================

A trial samples the space, composes the full training config with
``hydra.compose(overrides=<base overrides> + <trial overrides>)`` — exactly the config
``python -m copacc.cli.train <the same overrides>`` would run — and calls
:func:`copacc.run.train.fit_and_log`; its value is ``metrics[hparams_search.metric]``. The study
lives in persistent storage, so an interrupted search resumes and several workers share a study;
at the end the best trial becomes ``conf/experiment/best/<study>.yaml``, which
``python -m copacc.cli.train experiment=best/<study>`` reproduces.

The names below are imported from their modules on first use (``import copacc.search`` stays
cheap).

Examples
--------
>>> from copacc.search import param_overrides
>>> param_overrides({"model.decoder.lr": 0.001})
['model.decoder.lr=0.001']
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "run_search", "SearchConfigError", "SearchStopped", "ParamSpec", "PARAM_TYPES", "parse_space",
    "sample_params", "decode_params", "format_override_value", "param_overrides", "PruningReporter",
    "TrialSeededSampler", "best_experiment_yaml", "default_storage_url",
]

_WHERE = {
    "run_search": "runner", "SearchStopped": "runner",
    "SearchConfigError": "space", "ParamSpec": "space", "PARAM_TYPES": "space", "parse_space": "space",
    "sample_params": "space", "decode_params": "space", "format_override_value": "space",
    "param_overrides": "space",
    "PruningReporter": "pruning", "TrialSeededSampler": "sampler", "best_experiment_yaml": "best",
    "default_storage_url": "storage",
}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
