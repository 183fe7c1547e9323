"""Validation helpers of the twin's configuration: every check names the full key and the allowed range.

The configuration dataclasses (:mod:`copacc.data.twin.config`, :mod:`copacc.data.twin.config_behaviour`)
call these in their ``validate`` methods, so an impossible value stops a run before anything is
simulated, with a message such as ``twin.acc.time_gap_s = -1.0 is invalid: expected 0.5 <= value <= 4.0 (s)``.

Examples
--------
>>> try:
...     num("twin.x", 7.0, 0, 5, "s")
... except TwinConfigError as err:
...     print(err)
twin.x = 7.0 is invalid: expected 0 <= value <= 5 (s)
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["TwinConfigError", "INTENTS", "fail", "num", "pair", "per_intent", "probs", "ranged", "check_declared"]

#: Driver intents, ordered by acceleration level.
INTENTS: tuple[str, ...] = ("flying", "moderate", "aggressive")


class TwinConfigError(ValueError):
    """An impossible twin configuration; the message names the key and the allowed range."""


def fail(key: str, value: Any, expected: str) -> None:
    """Raise :class:`TwinConfigError` for ``key``."""
    raise TwinConfigError(f"{key} = {value!r} is invalid: expected {expected}")


def num(key: str, value: Any, lo: float | None = None, hi: float | None = None, unit: str = "",
        lo_open: bool = False) -> None:
    """Check that ``value`` is a finite number within [lo, hi] (or (lo, hi] when ``lo_open``)."""
    u = f" ({unit})" if unit else ""
    lo_s = "" if lo is None else f"{lo} {'<' if lo_open else '<='} "
    hi_s = "" if hi is None else f" <= {hi}"
    expected = f"{lo_s}value{hi_s}{u}"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        fail(key, value, f"a finite number, {expected}")
    if lo is not None and (value < lo or (lo_open and value == lo)):
        fail(key, value, expected)
    if hi is not None and value > hi:
        fail(key, value, expected)


def pair(key: str, value: Any, lo: float, hi: float, unit: str = "") -> None:
    """Check a [low, high] range parameter."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        fail(key, value, f"a [low, high] pair within [{lo}, {hi}] {unit}")
    num(f"{key}[0]", value[0], lo, hi, unit)
    num(f"{key}[1]", value[1], lo, hi, unit)
    if value[0] > value[1]:
        fail(key, value, f"low <= high, within [{lo}, {hi}] {unit}")


def per_intent(key: str, value: Any, lo: float, hi: float, unit: str) -> None:
    """Check a mapping with one number per intent."""
    if not isinstance(value, dict) or set(value) != set(INTENTS):
        fail(key, value, f"a mapping with exactly the keys {list(INTENTS)}")
    for k in INTENTS:
        num(f"{key}.{k}", value[k], lo, hi, unit)


def probs(key: str, value: Any, n: int | None = None) -> None:
    """Check a list of probabilities (each in [0, 1], summing to 1; ``n`` of them when given)."""
    if not isinstance(value, (list, tuple)) or not value or (n is not None and len(value) != n):
        fail(key, value, f"a list of {n if n is not None else '>= 1'} probabilities summing to 1")
    for i, p in enumerate(value):
        num(f"{key}[{i}]", p, 0, 1)
    if abs(sum(value) - 1.0) > 1e-6:
        fail(key, value, "probabilities summing to 1")


def ranged(default: Any, lo: float | None = None, hi: float | None = None, unit: str = "", *,
           kind: str = "num", lo_open: bool = False) -> Any:
    """A dataclass field whose allowed range is declared with it: ``mass_kg: float = ranged(1500.0, 500, 5000, "kg")``.

    ``kind`` is ``"num"`` (one number, :func:`num`) or ``"pair"`` (a ``[low, high]`` pair, :func:`pair`);
    :func:`check_declared` checks every such field of a config. A list default is copied per instance.
    """
    from dataclasses import field
    meta = {"check": (kind, lo, hi, unit, lo_open)}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda: type(default)(default), metadata=meta)
    return field(default=default, metadata=meta)


def check_declared(cfg: Any, prefix: str) -> None:
    """Check every field of the dataclass ``cfg`` declared with :func:`ranged`; keys are ``<prefix>.<field>``."""
    from dataclasses import fields
    for f in fields(cfg):
        spec = f.metadata.get("check")
        if spec is None:
            continue
        kind, lo, hi, unit, lo_open = spec
        key, value = f"{prefix}.{f.name}", getattr(cfg, f.name)
        if kind == "pair":
            pair(key, value, lo, hi, unit)
        else:
            num(key, value, lo, hi, unit, lo_open=lo_open)
