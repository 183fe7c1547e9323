"""Constructor-parameter checks shared by the ProfilePredictors (end-to-end baselines).

scikit-learn estimators validate their constructor arguments in ``fit``, never in ``__init__``;
these helpers raise a ``ValueError`` that names the parameter, its value and what was expected.
Used by :mod:`copacc.zoo.end_to_end`, :mod:`copacc.zoo.probabilistic` and (via ``end_to_end``, which
re-exports the three public checks) :mod:`copacc.zoo.mlp_profile`.

Examples
--------
>>> check_int_param("n_pca", 3, 1), check_real_param("reg_covar", 1e-6, 0.0, low_open=True)
(3, 1e-06)
>>> check_choice("weights", "uniform", ("distance", "uniform"))
'uniform'
"""

from __future__ import annotations

import math
from numbers import Integral, Real
from typing import Any

__all__ = ["check_int_param", "check_real_param", "check_random_state_param", "check_choice"]


def check_int_param(name: str, value: Any, minimum: int) -> int:
    """``value`` as an int >= ``minimum``, else a ValueError naming ``name``.

    >>> check_int_param("n_neighbors", 0, 1)
    Traceback (most recent call last):
    ...
    ValueError: n_neighbors = 0 is invalid: expected an integer >= 1
    """
    if not (isinstance(value, Integral) and not isinstance(value, bool) and value >= minimum):
        raise ValueError(f"{name} = {value!r} is invalid: expected an integer >= {minimum}")
    return int(value)


def check_real_param(name: str, value: Any, low: float, high: float = math.inf,
                     low_open: bool = False, high_open: bool = True) -> float:
    """``value`` as a finite float in the interval from ``low`` to ``high``, else a ValueError.

    >>> check_real_param("alpha", -1.0, 0.0)
    Traceback (most recent call last):
    ...
    ValueError: alpha = -1.0 is invalid: expected a number in [0.0, inf)
    """
    ok = isinstance(value, Real) and not isinstance(value, bool) and not math.isnan(value)
    if ok:
        v = float(value)
        ok = (v > low if low_open else v >= low) and (v < high if high_open else v <= high)
    if not ok:
        interval = f"{'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
        raise ValueError(f"{name} = {value!r} is invalid: expected a number in {interval}")
    return float(value)


def check_random_state_param(value: Any) -> None:
    """``random_state`` must be an int (>= 0) or None (NumPy Generators/RandomStates are refused so
    that a configuration always records the seed)."""
    if value is not None and not (isinstance(value, Integral) and not isinstance(value, bool) and value >= 0):
        raise ValueError(f"random_state = {value!r} is invalid: expected a non-negative int or None")


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``, else a ValueError naming ``name``."""
    if value not in choices:
        raise ValueError(f"{name} = {value!r} is invalid: expected one of {choices}")
    return value
