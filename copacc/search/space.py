"""The search space of an Optuna search: parse, sample, decode and write parameters as overrides.

A search space is the ``params`` node of ``conf/hparams_search/<name>.yaml``: one entry per
Hydra override key, each ``{type: float|int|categorical, low, high, log, step, choices}``::

    params:
      model.decoder.lr: {type: float, low: 1.0e-4, high: 1.0e-2, log: true}
      model.decoder.channels: {type: categorical, choices: [[16, 8], [32, 16]]}
      model/decoder: {type: categorical, choices: [cnn1d, none]}       # a config group choice
      ++model.classifier.max_depth: {type: int, low: 2, high: 24}      # a key the config lacks

:func:`parse_space` checks it (every error names the key), :func:`sample_params` draws a trial's
values, :func:`decode_params` turns Optuna's stored values back into config values and
:func:`param_overrides` writes values as Hydra overrides (:func:`format_override_value`).

Examples
--------
>>> param_overrides(sample_params(optuna.trial.FixedTrial({"model.decoder.hidden": 32}),
...                               {"model.decoder.hidden": {"type": "int", "low": 8, "high": 64}}))
['model.decoder.hidden=32']
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import optuna

__all__ = [
    "NODE", "PARAM_TYPES", "SearchConfigError", "ParamSpec", "parse_space", "sample_params", "decode_params",
    "format_override_value", "param_overrides",
]

#: the config node of a search (``hparams_search``), named in every error message.
NODE = "hparams_search"
PARAM_TYPES = ("float", "int", "categorical")
_FIELDS = {"float": ("low", "high", "log", "step"), "int": ("low", "high", "log", "step"),
           "categorical": ("choices",)}
_PLAIN_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")


class SearchConfigError(ValueError):
    """A bad ``hparams_search`` node or search command (the message names the key)."""


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _is_primitive(x: Any) -> bool:
    return x is None or isinstance(x, (bool, int, float, str))


@dataclass(frozen=True)
class ParamSpec:
    """One parameter of a search space.

    Attributes
    ----------
    key : str
        The override key as written in the space: a config key (``model.decoder.lr``), a key to add
        (``++model.classifier.max_depth``) or a config group (``model/decoder``).
    name : str
        The Optuna parameter name: ``key`` without its ``+`` prefix.
    type : str
        ``"float"``, ``"int"`` or ``"categorical"``.
    low, high, step : float or int or None
        Range and step (numeric types).
    log : bool
        Sample on a log scale (numeric types).
    choices : tuple
        The config values to choose from (categorical).
    labels : tuple
        What Optuna stores for each choice: the choice itself when it is None, bool, int, float or
        str, else its override text (``"[32,16]"``), since Optuna's storage only keeps primitives.
    """

    key: str
    name: str
    type: str
    low: float | int | None = None
    high: float | int | None = None
    step: float | int | None = None
    log: bool = False
    choices: tuple = ()
    labels: tuple = ()

    @property
    def is_group(self) -> bool:
        """True for a config-group choice (``model/decoder``)."""
        return "/" in self.name

    def distribution(self) -> optuna.distributions.BaseDistribution:
        """The Optuna distribution of this parameter."""
        if self.type == "float":
            return optuna.distributions.FloatDistribution(self.low, self.high, log=self.log, step=self.step)
        if self.type == "int":
            return optuna.distributions.IntDistribution(self.low, self.high, log=self.log, step=self.step)
        return optuna.distributions.CategoricalDistribution(self.labels)

    def suggest(self, trial: optuna.trial.BaseTrial) -> Any:
        """Sample this parameter from ``trial``; return the config value."""
        if self.type == "float":
            return trial.suggest_float(self.name, self.low, self.high, log=self.log, step=self.step)
        if self.type == "int":
            return trial.suggest_int(self.name, self.low, self.high, log=self.log, step=self.step)
        return self.decode(trial.suggest_categorical(self.name, list(self.labels)))

    def decode(self, stored: Any) -> Any:
        """The config value of ``stored``, a value Optuna holds for this parameter."""
        if self.type != "categorical":
            return stored
        for label, choice in zip(self.labels, self.choices):
            if label == stored and type(label) is type(stored):
                return choice
        raise SearchConfigError(f"{NODE}.params[{self.key!r}]: {stored!r} is not one of its choices "
                                f"{list(self.labels)}")


def _categorical(where: str, key: str, name: str, spec: Mapping[str, Any]) -> ParamSpec:
    choices = spec.get("choices")
    if isinstance(choices, (str, bytes)) or not isinstance(choices, Sequence) or not choices:
        raise SearchConfigError(f"{where}.choices: expected a non-empty list, got {choices!r}")
    choices = tuple(choices)
    try:
        labels = tuple(c if _is_primitive(c) else format_override_value(c) for c in choices)
    except ValueError as err:
        raise SearchConfigError(f"{where}.choices: {err}") from None
    if len({(type(x), x) for x in labels}) != len(labels):
        raise SearchConfigError(f"{where}.choices: duplicate choices in {list(choices)}")
    if "/" in name and not all(isinstance(c, str) or c is None for c in choices):
        raise SearchConfigError(f"{where}.choices: a config group's choices are option names (strings)")
    return ParamSpec(key, name, "categorical", choices=choices, labels=labels)


def _numeric(where: str, key: str, name: str, ptype: str, spec: Mapping[str, Any]) -> ParamSpec:
    for field in ("low", "high"):
        if field not in spec:
            raise SearchConfigError(f"{where}: type {ptype} needs '{field}'")
    low, high, step, log = spec["low"], spec["high"], spec.get("step"), spec.get("log", False)
    if "/" in name:
        raise SearchConfigError(f"{where}: a config group choice must be of type categorical")
    if not isinstance(log, bool):
        raise SearchConfigError(f"{where}.log: expected true or false, got {log!r}")
    if ptype == "int":
        for field, x in (("low", low), ("high", high), ("step", 1 if step is None else step)):
            if not isinstance(x, int) or isinstance(x, bool):
                raise SearchConfigError(f"{where}.{field}: expected an integer, got {x!r}")
        low, high, step = int(low), int(high), int(1 if step is None else step)
    else:
        for field, x in (("low", low), ("high", high), ("step", 1.0 if step is None else step)):
            if not _is_number(x):
                raise SearchConfigError(f"{where}.{field}: expected a number, got {x!r}")
        low, high, step = float(low), float(high), None if step is None else float(step)
    out = ParamSpec(key, name, ptype, low=low, high=high, step=step, log=log)
    try:
        out.distribution()   # Optuna's own checks: low <= high, log needs low > 0, not log and step, ...
    except ValueError as err:
        raise SearchConfigError(f"{where}: {err}") from None
    return out


def _spec(key: Any, spec: Any) -> ParamSpec:
    where = f"{NODE}.params[{key!r}]"
    if not isinstance(key, str) or not key.lstrip("+"):
        raise SearchConfigError(f"{where}: a parameter key must be a non-empty override key")
    if not isinstance(spec, Mapping):
        raise SearchConfigError(f"{where}: expected a mapping {{type: float|int|categorical, ...}}, got {spec!r}")
    ptype = spec.get("type")
    if ptype not in PARAM_TYPES:
        raise SearchConfigError(f"{where}.type = {ptype!r} is not one of {', '.join(PARAM_TYPES)}")
    unknown = sorted(set(spec) - {"type", *_FIELDS[ptype]})
    if unknown:
        raise SearchConfigError(f"{where}: unknown field(s) {unknown} for type {ptype}; "
                                f"allowed: {', '.join(_FIELDS[ptype])}")
    name = key.lstrip("+")
    if key.startswith("+") and "/" in name:
        raise SearchConfigError(f"{where}: a config group choice takes no '+' prefix")
    if ptype == "categorical":
        return _categorical(where, key, name, spec)
    return _numeric(where, key, name, ptype, spec)


def parse_space(params: Mapping[str, Any]) -> list[ParamSpec]:
    """Check a search space (the ``params`` node) and return its parameters.

    Parameters
    ----------
    params : Mapping
        ``{override key: {type: float|int|categorical, low, high, log, step, choices}}``.

    Returns
    -------
    list of ParamSpec
        In the order of ``params``.

    Raises
    ------
    SearchConfigError
        For an empty space, an unknown type or field, a missing or ill-typed bound, an empty or
        duplicated choice list, or two keys naming the same parameter; the message names the key.

    Examples
    --------
    >>> [(p.name, p.type) for p in parse_space({"model.decoder.lr": {"type": "float", "low": 1e-4, "high": 1e-2,
    ...                                                                "log": True}})]
    [('model.decoder.lr', 'float')]
    >>> parse_space({"model.decoder.lr": {"type": "floot", "low": 0, "high": 1}})
    ... # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    copacc.search.space.SearchConfigError: hparams_search.params['model.decoder.lr'].type = 'floot' is not one of ...
    """
    if not isinstance(params, Mapping) or not params:
        raise SearchConfigError(f"{NODE}.params: expected a non-empty mapping of override keys to "
                                f"{{type: float|int|categorical, ...}}, got {params!r}")
    specs = [_spec(k, v) for k, v in params.items()]
    names = [s.name for s in specs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise SearchConfigError(f"{NODE}.params: {dup} given more than once (with different '+' prefixes)")
    return specs


def sample_params(trial: optuna.trial.BaseTrial, params: Mapping[str, Any] | Sequence[ParamSpec]) -> dict[str, Any]:
    """Sample every parameter of a search space from ``trial``.

    Parameters
    ----------
    trial : optuna.trial.BaseTrial
        A trial (``Trial``, ``FixedTrial``, ...).
    params : Mapping or sequence of ParamSpec
        The ``params`` node (checked with :func:`parse_space`) or its parsed parameters.

    Returns
    -------
    dict
        Override key (as written in the space) -> config value (a categorical choice is the
        choice itself, e.g. the list ``[32, 16]``).

    Examples
    --------
    >>> space = {"model.decoder.hidden": {"type": "int", "low": 8, "high": 64},
    ...          "model.decoder.channels": {"type": "categorical", "choices": [[16, 8], [32, 16]]}}
    >>> sample_params(optuna.trial.FixedTrial({"model.decoder.hidden": 32, "model.decoder.channels": "[32,16]"}), space)
    {'model.decoder.hidden': 32, 'model.decoder.channels': [32, 16]}
    """
    specs = params if isinstance(params, Sequence) else parse_space(params)
    return {s.key: s.suggest(trial) for s in specs}


def decode_params(stored: Mapping[str, Any], params: Mapping[str, Any] | Sequence[ParamSpec]) -> dict[str, Any]:
    """Config values of a trial's ``params`` (Optuna's stored values), by parameter name (no ``+``)."""
    specs = params if isinstance(params, Sequence) else parse_space(params)
    return {s.name: s.decode(stored[s.name]) for s in specs if s.name in stored}


def format_override_value(value: Any) -> str:
    """``value`` in Hydra's override grammar (the text after ``key=``).

    Strings are always quoted (so ``"true"`` or ``"1"`` stay strings); floats keep every digit
    (``repr``), so the override parses back to the same number.

    Raises
    ------
    ValueError
        For a string with a backslash or a value of another type than None, bool, int, float, str,
        list or dict.

    Examples
    --------
    >>> [format_override_value(v) for v in (None, True, 3, 1e-05, "mse", [32, 16], {"a": 0.5})]
    ['null', 'true', '3', '1e-05', "'mse'", '[32,16]', '{a:0.5}']
    """
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        if "\\" in value:
            raise ValueError(f"{value!r}: a string with a backslash cannot be written as a Hydra override")
        return "'" + value.replace("'", "\\'") + "'"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(format_override_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        items = []
        for k, v in value.items():
            if not isinstance(k, str) or not _PLAIN_KEY.match(k):
                raise ValueError(f"{k!r}: a dict key in an override must be a plain identifier")
            items.append(f"{k}:{format_override_value(v)}")
        return "{" + ",".join(items) + "}"
    raise ValueError(f"{value!r} ({type(value).__name__}) cannot be written as a Hydra override")


def param_overrides(values: Mapping[str, Any]) -> list[str]:
    """The Hydra overrides of sampled values (:func:`sample_params`): ``["key=value", ...]``.

    Examples
    --------
    >>> param_overrides({"model.decoder.lr": 0.001, "model/decoder": "none", "++model.classifier.max_depth": 7})
    ['model.decoder.lr=0.001', "model/decoder='none'", '++model.classifier.max_depth=7']
    """
    return [f"{k}={format_override_value(v)}" for k, v in values.items()]
