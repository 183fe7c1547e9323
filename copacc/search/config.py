"""The settings of a search: the ``hparams_search`` node, the base overrides, the trials' configs.

``hparams_search=<name>`` puts a node ``hparams_search:`` in the app's config (from
``conf/hparams_search/<name>.yaml``): the study name, the metric (a key of the metrics
:func:`copacc.run.train.fit_and_log` returns, e.g. ``test/override/mse``), its direction, the number
of trials, the storage, the sampler and pruner (``_target_`` configs) and ``params``, the space
(:mod:`copacc.search.space`). :func:`read_node` checks it and fills the defaults.

Every other command-line override (``model/decoder=none``, ``experiment=paper``, twin settings, ...)
is the *base* of every trial (:func:`base_overrides`). A trial's training config is
``hydra.compose(overrides=<base overrides> + <trial overrides>)`` (:meth:`SearchSettings.compose`),
exactly the config ``python -m copacc.cli.train <the same overrides>`` would run.

Examples
--------
>>> base_overrides(["hparams_search=cnn_decoder", "hparams_search.n_trials=5", "model/decoder=none"])
['model/decoder=none']
>>> searchpath_override(["file:///tmp/conf"])
["hydra.searchpath=['file:///tmp/conf']"]
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf, open_dict

from copacc.paths import CONF_DIR
from copacc.search.space import NODE, ParamSpec, SearchConfigError, format_override_value, parse_space
from copacc.search.storage import default_storage_url

__all__ = ["DEFAULTS", "read_node", "base_overrides", "searchpath_override", "check_keys",
           "SearchSettings"]

_REQUIRED = ("study_name", "metric", "direction", "n_trials", "params")
#: the optional keys of the ``hparams_search`` node and their defaults.
DEFAULTS: dict[str, Any] = {"storage": None, "best_out": None, "sampler": None, "pruner": None,
                            "heartbeat_interval": 30, "grace_period": 120, "max_retry": 1, "exclusive": False,
                            "max_failures_in_a_row": 5, "poll_interval": 5}
_MISSING = object()


def read_node(cfg: DictConfig) -> dict[str, Any]:
    """The ``hparams_search`` node of ``cfg`` as a plain dict with defaults, checked.

    Raises
    ------
    SearchConfigError
        For a missing node (the message lists the search spaces), a missing key or a bad value.
    """
    hs_cfg = cfg.get(NODE) if NODE in cfg else None
    if hs_cfg is None:
        try:
            from hydra.core.global_hydra import GlobalHydra
            names = sorted(GlobalHydra.instance().config_loader().get_group_options(NODE))
        except Exception:  # noqa: BLE001 - only for the message
            names = sorted(p.stem for p in (CONF_DIR / NODE).glob("*.yaml"))
        raise SearchConfigError(f"choose a search space: {NODE}=<name>, one of [{', '.join(names)}]")
    hs = OmegaConf.to_container(hs_cfg, resolve=True)
    if not isinstance(hs, dict):
        raise SearchConfigError(f"{NODE}: expected a mapping, got {hs!r}")
    missing = [k for k in _REQUIRED if hs.get(k) is None]
    if missing:
        raise SearchConfigError(f"{NODE}: missing {', '.join(missing)} (see conf/{NODE}/cnn_decoder.yaml)")
    hs = {**DEFAULTS, **hs}
    if str(hs["direction"]) not in ("minimize", "maximize"):
        raise SearchConfigError(f"{NODE}.direction = {hs['direction']!r}: expected minimize or maximize")
    for key, lo in (("n_trials", 1), ("heartbeat_interval", 1), ("grace_period", 1), ("max_failures_in_a_row", 1)):
        if not isinstance(hs[key], int) or isinstance(hs[key], bool) or hs[key] < lo:
            raise SearchConfigError(f"{NODE}.{key} = {hs[key]!r}: expected an integer >= {lo}")
    if hs["max_retry"] is not None and (not isinstance(hs["max_retry"], int) or hs["max_retry"] < 0):
        raise SearchConfigError(f"{NODE}.max_retry = {hs['max_retry']!r}: expected an integer >= 0 or null")
    if not isinstance(hs["study_name"], str) or not hs["study_name"].strip() or "/" in hs["study_name"]:
        raise SearchConfigError(f"{NODE}.study_name = {hs['study_name']!r}: expected a name without '/'")
    return hs


def _is_search_override(key: str) -> bool:
    key = key.lstrip("+~")
    return key == NODE or key.startswith(NODE + ".") or key.startswith(NODE + "@")


def base_overrides(task: Sequence[str]) -> list[str]:
    """The app's task overrides without those of the search itself (``hparams_search...``)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    parsed = OverridesParser.create().parse_overrides(list(task))
    return [o.input_line for o in parsed if not _is_search_override(o.key_or_group)]


def searchpath_override(paths: Sequence[str]) -> list[str]:
    """``["hydra.searchpath=[...]"]`` selecting ``paths`` (``[]`` for none)."""
    if not paths:
        return []
    return ["hydra.searchpath=[" + ",".join(format_override_value(str(p)) for p in paths) + "]"]


def check_keys(cfg: DictConfig, specs: Sequence[ParamSpec]) -> None:
    """Fail early on a value key the composed config lacks (unless '+'-prefixed).

    Must run inside a Hydra app (a group parameter must name one of the app's config groups).
    """
    groups = set(HydraConfig.get().runtime.choices)
    for s in specs:
        if s.is_group:
            if s.name not in groups:
                known = sorted(g for g in groups if not g.startswith("hydra"))
                raise SearchConfigError(f"{NODE}.params[{s.key!r}]: {s.name} is not a config group "
                                        f"(groups: {', '.join(known)})")
        elif not s.key.startswith("+") and not any(o.is_group for o in specs):
            if OmegaConf.select(cfg, s.name, default=_MISSING) is _MISSING:
                raise SearchConfigError(
                    f"{NODE}.params[{s.key!r}]: {s.name} is not a key of the composed config "
                    f"(another config group choice? write '++{s.name}' to add it)")


@dataclass
class SearchSettings:
    """What one worker of a search needs to know, read from the app's config and Hydra's state.

    Build it with :meth:`from_app` inside the Hydra app.
    """

    hs: dict[str, Any]                  #: the checked ``hparams_search`` node (:func:`read_node`)
    specs: list[ParamSpec]              #: the parsed search space
    space_name: str                     #: the ``hparams_search`` choice (or the study name)
    config_name: str                    #: the app's primary config
    searchpath: list[str]               #: the app's ``hydra.searchpath``
    base_overrides: list[str]           #: the overrides of every trial (:func:`base_overrides`)
    run_dir: Path                       #: the search job's output folder
    experiment: str                     #: the MLflow experiment
    storage_url: str                    #: the Optuna storage
    tracking_uri: str                   #: the MLflow store
    study_name: str = field(init=False)
    metric: str = field(init=False)
    direction: str = field(init=False)
    n_trials: int = field(init=False)

    def __post_init__(self) -> None:
        self.study_name = str(self.hs["study_name"])
        self.metric = str(self.hs["metric"])
        self.direction = str(self.hs["direction"])
        self.n_trials = int(self.hs["n_trials"])

    @classmethod
    def from_app(cls, cfg: DictConfig) -> SearchSettings:
        """The settings of the running Hydra app whose config is ``cfg``.

        Raises
        ------
        SearchConfigError
            For a missing or bad ``hparams_search`` node or space, or a space key the config lacks.
        """
        from copacc import tracking

        hc = HydraConfig.get()
        hs = read_node(cfg)
        specs = parse_space(hs["params"])
        out = cls(hs=hs, specs=specs, space_name=hc.runtime.choices.get(NODE) or str(hs["study_name"]),
                  config_name=hc.job.config_name or "search", searchpath=[str(p) for p in (hc.searchpath or [])],
                  base_overrides=base_overrides(hc.overrides.task), run_dir=Path(hc.runtime.output_dir),
                  experiment=str(cfg.experiment_name), storage_url=str(hs["storage"] or default_storage_url()),
                  tracking_uri=tracking.tracking_uri())
        check_keys(cfg, specs)
        return out

    def compose(self, overrides: Sequence[str]) -> tuple[DictConfig, dict[str, str | None]]:
        """The training config of ``overrides`` and its config-group choices (no ``hydra/`` groups)."""
        cfg = hydra.compose(config_name=self.config_name,
                            overrides=[*overrides, *searchpath_override(self.searchpath)],
                            return_hydra_config=True)
        choices = {str(k): (None if v is None else str(v)) for k, v in cfg.hydra.runtime.choices.items()
                   if not str(k).startswith("hydra/")}
        with open_dict(cfg):
            del cfg["hydra"]
        return cfg, choices
