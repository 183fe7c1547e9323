"""The sampler of a search: reproducible per trial, built from the ``hparams_search.sampler`` config.

A seeded Optuna sampler keeps its random state in the process, so a resumed search would repeat
the first trials' parameters and two workers with the same seed would draw the same ones.
:class:`TrialSeededSampler` rebuilds the sampler for every trial with a seed mixed from the root
seed and the trial number; :func:`make_sampler` builds it from the ``sampler`` node (a
``_target_`` config whose ``seed`` is the root seed).

Examples
--------
>>> s = make_sampler({"_target_": "optuna.samplers.RandomSampler", "seed": 0})
>>> type(s).__name__, type(s.inner).__name__
('TrialSeededSampler', 'RandomSampler')
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import optuna
from hydra.utils import instantiate
from optuna.trial import FrozenTrial, TrialState

from copacc.search.space import NODE, SearchConfigError

__all__ = ["TrialSeededSampler", "make_sampler"]


def _mix_seed(seed: int, number: int) -> int:
    import numpy as np
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFF, int(number)]).generate_state(1)[0])


class TrialSeededSampler(optuna.samplers.BaseSampler):
    """A seeded sampler rebuilt for each trial, with a seed mixed from ``seed`` and the trial number.

    A seeded sampler's random state lives in the process: a resumed search (a new process)
    would start it again and repeat the first trials' parameters, and two workers with the same
    seed would draw the same ones. Rebuilding the sampler for each trial from ``(seed, trial
    number)`` makes every trial's draw reproducible and different. Samplers keep their history
    in the storage (TPE, CMA-ES, GP, ... read the finished trials), so rebuilding loses nothing.

    Parameters
    ----------
    factory : callable
        ``factory(seed) -> BaseSampler``.
    seed : int
        Root seed.
    """

    def __init__(self, factory: Callable[[int], optuna.samplers.BaseSampler], seed: int) -> None:
        self._factory = factory
        self._seed = int(seed)
        self._number: int | None = None
        self._inner = factory(self._seed)

    @property
    def inner(self) -> optuna.samplers.BaseSampler:
        """The sampler of the current trial."""
        return self._inner

    def _for(self, trial: FrozenTrial) -> optuna.samplers.BaseSampler:
        if trial.number != self._number:
            self._inner = self._factory(_mix_seed(self._seed, trial.number))
            self._number = trial.number
        return self._inner

    def before_trial(self, study: optuna.Study, trial: FrozenTrial) -> None:
        self._for(trial).before_trial(study, trial)

    def infer_relative_search_space(self, study: optuna.Study, trial: FrozenTrial) -> dict:
        return self._for(trial).infer_relative_search_space(study, trial)

    def sample_relative(self, study: optuna.Study, trial: FrozenTrial, search_space: dict) -> dict:
        return self._for(trial).sample_relative(study, trial, search_space)

    def sample_independent(self, study: optuna.Study, trial: FrozenTrial, param_name: str,
                           param_distribution: optuna.distributions.BaseDistribution) -> Any:
        return self._for(trial).sample_independent(study, trial, param_name, param_distribution)

    def after_trial(self, study: optuna.Study, trial: FrozenTrial, state: TrialState,
                    values: Sequence[float] | None) -> None:
        self._for(trial).after_trial(study, trial, state, values)

    def reseed_rng(self) -> None:
        """No-op: the seed of each trial is fixed by design."""


def make_sampler(scfg: Mapping[str, Any] | None) -> optuna.samplers.BaseSampler:
    """The sampler of the ``hparams_search.sampler`` node.

    Parameters
    ----------
    scfg : Mapping or None
        A ``_target_`` config; empty or None gives Optuna's default ``TPESampler()``. With a
        ``seed``, the sampler is a :class:`TrialSeededSampler` rooted at that seed.

    Raises
    ------
    SearchConfigError
        When the config cannot be instantiated.
    """
    if not scfg:
        return optuna.samplers.TPESampler()
    scfg = dict(scfg)
    seed = scfg.pop("seed", None)
    try:
        if seed is None:
            return instantiate(scfg)
        return TrialSeededSampler(lambda s: instantiate(scfg, seed=s), int(seed))
    except Exception as err:
        raise SearchConfigError(f"{NODE}.sampler: cannot instantiate {scfg}: {err}") from err
