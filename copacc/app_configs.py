"""The typed root configs of copacc's commands: one dataclass per command, registered in Hydra's ConfigStore.

Each command has its own primary config, ``conf/<command>.yaml``; its defaults list starts with the
schema of that command (``schema_<command>``, a dataclass below), so Hydra type-checks every root key
when it composes: ``seed=abc`` stops with ``Value 'abc' of type 'str' could not be converted to
Integer · full_key: seed``, and a misspelt key with ``Key 'sede' not in 'TrainApp'`` before any app
code runs. The dataclasses share their keys by inheritance (:class:`CommonKeys` ⊂ :class:`DataKeys` ⊂
:class:`TrackedKeys`), so a key means one thing in every command.

What a type cannot say — a seed ``>= 0``, a folder that must exist — is each key's ``metadata``
(``low``, ``path``), checked by :func:`check_config` when a task starts; its message names the key,
what was expected and what was given. The same metadata writes each command's ``--help``
(:func:`help_text`, through the ``${copacc.help:<command>}`` resolver of ``conf/common/hydra.yaml``).
Groups (``model``, ``protocol``, ...) are ``Any``: their own keys are checked where they are
instantiated.

Examples
--------
>>> from omegaconf import OmegaConf
>>> cfg = OmegaConf.structured(TrainApp)
>>> cfg.seed, cfg.reuse
(0, True)
>>> check_config(OmegaConf.merge(cfg, {"seed": 3}))
>>> check_config(OmegaConf.create({"seed": -1}))
Traceback (most recent call last):
...
copacc.app_configs.ConfigError: config key 'seed': expected an integer >= 0 (the root seed of numpy's generators), got -1 (int)
>>> print(help_text("eventset").splitlines()[0])
copacc.cli.eventset: build an EventSet from the twin's logs or yours, and summarise it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ConfigError", "COMMANDS", "DETECT_IGNORE", "CommonKeys", "DataKeys", "TrackedKeys", "TwinApp", "EventSetApp", "TrainApp",
           "SearchApp", "DetectApp", "PredictApp", "ValidateApp", "ClosedLoopApp", "FleetApp", "ExportApp",
           "check_config", "help_text", "key_specs", "register_schemas"]


class ConfigError(ValueError):
    """A config value that cannot be used; the message names the key."""


def key(default: Any, help: str, *, low: int | None = None, path: str | None = None, what: str | None = None,
        factory: Any = None) -> Any:
    """A root key: its default, one line of help, and the checks a type cannot express.

    ``low``: an integer ``>= low`` (``what`` says what it counts); ``path``: ``"dir"`` (must exist),
    ``"file"`` (must exist) or ``"writable-dir"`` (a folder, or nothing yet); ``what="name"``: a
    non-empty string.
    """
    md = {"help": help, "low": low, "path": path, "what": what}
    if factory is not None:
        return field(default_factory=factory, metadata=md)
    return field(default=default, metadata=md)


def group(help: str) -> Any:
    """A config group's node (``model``, ``twin``, ...): typed by its own ``_target_``, not here."""
    return field(default=None, metadata={"help": help, "group": True})


#: files in a logs folder that are never logs (``detect_ignore``'s default; :data:`copacc.run.detect.DEFAULT_IGNORE`)
DETECT_IGNORE: tuple[str, ...] = ("annotations.csv", "trips.csv", "lane_changes.csv", "detect_skipped.csv", "*.tmp",
                                  ".*")


@dataclass
class CommonKeys:
    """Keys of every command that simulates the twin or reads data."""

    seed: int = key(0, "root seed: same config + same seed -> byte-identical files and identical numbers", low=0,
                    what="the root seed of numpy's generators")
    n_jobs: int = key(2, "worker processes for the twin (the results do not depend on it)", low=1,
                      what="worker processes")
    cache_dir: str = key("${oc.env:COPACC_CACHE,data/cache}", "simulated data sets are cached here, keyed by "
                         "(twin config, seed, code)", path="writable-dir")
    out_dir: str | None = key(None, "write the twin's data set to this folder instead of the cache",
                                 path="writable-dir")
    force: bool = key(False, "simulate (and build) again even if the cache holds the result")
    progress: bool = key(True, "progress bars")
    sweep_id: str = key("${copacc.sweep_id:}", "--multirun: the sweep's identity (its jobs share it)")
    twin: Any = group("the digital twin (conf/data/twin.yaml; every key of copacc.data.twin.config.TwinConfig)")


@dataclass
class DataKeys(CommonKeys):
    """Keys of every command that builds or reads an EventSet: the twin's, or one from your logs."""

    logs: str | None = key(None, "folder with one log per trip: <trip>.parquet | .mf4 | .csv | .log (candump); "
                              "null: the twin", path="dir")
    annotations: str | None = key(None, "CSV: trip, event, t0, t_end (default: <logs>/../annotations.csv)",
                                     path="file")
    trips: str | None = key(None, "CSV: trip, trip_type[, driver] (optional)", path="file")
    channels: str | None = key(None, "channel map: a name in conf/data/channels/ or a YAML path", path="map")
    eventset_out: str | None = key(None, "where to save the EventSet (default: beside the logs, keyed by their "
                                      "files, annotations, map and build config)", path="writable-dir")
    eventset: str | None = key(None, "a prebuilt EventSet folder (eventset.json + .parquet): used as is",
                                  path="dir")
    build: Any = group("the EventSet build (conf/build/default.yaml)")


@dataclass
class TrackedKeys(DataKeys):
    """Keys of every command that fits models and tracks them in MLflow."""

    experiment_name: str = key("default", "MLflow experiment the runs go to", what="name")
    tracking_uri: str | None = key(None, "a shared store (http://host:5000, postgresql://user@host/db); null: "
                                      "$MLFLOW_TRACKING_URI, else ./mlruns (SQLite)")
    reuse: bool = key(True, "return the FINISHED run with the same configuration, seed, data and code instead of "
                      "training again")
    register: bool = key(False, "also register the logged model in the Model Registry as copacc-<config label>")
    model: Any = group("the model: a ProfilePredictor of the zoo (conf/model/)")
    protocol: Any = group("the evaluation protocol: paper (80/20) or cv (conf/protocol/)")


@dataclass
class TwinApp(CommonKeys):
    """copacc.cli.twin: simulate (or reuse) the twin's data set and summarise it."""

    n_examples: int = key(4, "example events in the figure (one per mode, where available)", low=0, what="a count")
    report: bool = key(False, "also print the realism report (logged ACC / human driving vs references)")
    realism: Any = group("reference values of the realism report (conf/realism/default.yaml)")


@dataclass
class EventSetApp(DataKeys, TwinApp):
    """copacc.cli.eventset: build an EventSet from the twin's logs or yours, and summarise it."""


@dataclass
class TrainApp(TrackedKeys):
    """copacc.cli.train: train and evaluate a model under a protocol, tracked in MLflow."""


@dataclass
class SearchApp(TrackedKeys):
    """copacc.cli.search: an Optuna search over any key of the training config (hparams_search=<space>)."""

    hparams_search: Any = group("the search space and study (conf/hparams_search/)")


@dataclass
class DetectApp(TrackedKeys):
    """copacc.cli.detect: find the overtakes in logs without an annotator (lane or kinematic detector)."""

    detect_out: str | None = key(None, "folder for the detected annotations and figures (default: beside the "
                                    "logs, or in the twin's data set)", path="writable-dir")
    detect_ignore: list[str] = key(None, "files in the logs folder that are not logs (shell patterns on the name)",
                                   factory=lambda: list(DETECT_IGNORE))
    n_figures: int = key(3, "trips with a detection figure", low=0, what="a count")
    downstream: bool = key(False, "also train the paper pipeline on the detected annotations and compare")
    detector: Any = group("the overtake detector: lane or kinematic (conf/detector/)")


@dataclass
class PredictApp(TrackedKeys):
    """copacc.cli.predict: a tracked (or exported) model's profiles for new events."""

    n_examples: int = key(4, "example events in the figure", low=0, what="a count")
    predict: Any = group("the model to load and where the predictions go (conf/predict/default.yaml)")


@dataclass
class ValidateApp(TrackedKeys):
    """copacc.cli.validate: counterfactual validation of the predicted profiles against the twin's truth."""

    validate: Any = group("the validation settings (conf/validate/default.yaml)")
    closed_loop: Any = group("the closed loop the validation drives (conf/closed_loop/default.yaml)")


@dataclass
class ClosedLoopApp(TrackedKeys):
    """copacc.cli.closed_loop: drive the twin's overtakes again with the learnt profile as the ACC's reference."""

    closed_loop: Any = group("the closed-loop settings (conf/closed_loop/default.yaml)")


@dataclass
class FleetApp(TrackedKeys):
    """copacc.cli.fleet: a personal model per driver of a fleet, on a Dask engine."""

    fleet: Any = group("the fleet job (conf/fleet/default.yaml)")
    engine: Any = group("where the tasks run: a local Dask cluster, serial, or engine.address=tcp://host:8786")


@dataclass
class ExportApp:
    """copacc.cli.export: export a tracked training run's model to ONNX, checked against Python."""

    run_id: str | None = key(None, "the training run (required)")
    format: str = key("onnx", "the only format")
    name: str | None = key(None, "the folder under out_dir (default: <config label>-<run id[:8]>)")
    out_dir: str = key("models", "the project's zoo of exported models (git-ignored)", path="writable-dir")
    tolerance_mps2: float = key(1e-4, "largest |exported - Python| allowed over every event of the run's EventSet")
    tracking_uri: str | None = key(None, "the store the run is in (null: $MLFLOW_TRACKING_URI, else ./mlruns)")
    log: bool = key(True, "also log the graph and the model card to the run")


#: command -> its schema (``conf/<command>.yaml`` starts with ``schema_<command>``)
COMMANDS: dict[str, type] = {
    "twin": TwinApp, "eventset": EventSetApp, "train": TrainApp, "search": SearchApp, "detect": DetectApp,
    "predict": PredictApp, "validate": ValidateApp, "closed_loop": ClosedLoopApp, "fleet": FleetApp,
    "export": ExportApp,
}


def register_schemas() -> None:
    """Store every command's schema in Hydra's ConfigStore as ``schema_<command>`` (idempotent; called by the
    ``hydra_plugins.copacc_schemas`` plugin, which Hydra imports when it starts)."""
    from hydra.core.config_store import ConfigStore
    cs = ConfigStore.instance()
    for name, schema in COMMANDS.items():
        cs.store(name=f"schema_{name}", node=schema)


def key_specs() -> dict[str, dict[str, Any]]:
    """Every root key's metadata (help, checks), over all commands; a key means the same in each."""
    out: dict[str, dict[str, Any]] = {}
    for schema in COMMANDS.values():
        for f in dataclasses.fields(schema):
            out.setdefault(f.name, {**f.metadata, "type": f.type})
    return out


def _bad(name: str, expected: str, value: Any) -> ConfigError:
    return ConfigError(f"config key {name!r}: expected {expected}, got {value!r} ({type(value).__name__})")


def _check_path(name: str, value: Any, kind: str) -> None:
    if value is None:
        return
    if not isinstance(value, str) or not value.strip():
        raise _bad(name, "a path", value)
    if kind == "map" and not (value.endswith((".yaml", ".yml")) or "/" in value):
        return                                      # a map's name in conf/data/channels/, resolved by the loader
    p = Path(value)
    if kind in ("file", "map") and not p.is_file():
        raise ConfigError(f"config key {name!r}: file {p} does not exist" + (" (it is a folder)" if p.is_dir() else ""))
    if kind == "dir" and not p.is_dir():
        raise ConfigError(f"config key {name!r}: folder {p} does not exist" + (" (it is a file)" if p.is_file() else ""))
    if kind == "writable-dir" and p.exists() and not p.is_dir():
        raise ConfigError(f"config key {name!r}: {p} is a file, a folder is needed")


def check_config(cfg: Any) -> None:
    """Check what the types cannot: ranges, paths, names; raises :class:`ConfigError` naming the key.

    Runs first in every task, before a cache folder is touched. A config composed by Hydra has had its
    types checked already; one built by hand (a test, a library call) gets them checked here too.
    """
    from omegaconf import OmegaConf
    specs = key_specs()
    for name in cfg:
        spec = specs.get(str(name))
        if spec is None or spec.get("group"):
            continue
        value = OmegaConf.select(cfg, str(name), throw_on_missing=False)
        if spec["low"] is not None:
            if isinstance(value, bool) or not isinstance(value, int) or value < spec["low"]:
                raise _bad(str(name), f"an integer >= {spec['low']} ({spec['what']})", value)
        elif spec["type"] in (bool, "bool") and not isinstance(value, bool):
            raise _bad(str(name), "true or false", value)
        elif spec["what"] == "name" and (not isinstance(value, str) or not value.strip()):
            raise _bad(str(name), "a non-empty MLflow experiment name", value)
        if spec["path"]:
            _check_path(str(name), value, spec["path"])


def _type_name(t: Any) -> str:
    s = t if isinstance(t, str) else getattr(t, "__name__", str(t))
    return s.replace(" | None", "|null")


_GROUP_HELP = {"debug": "small settings for a smoke run", "experiment": "overrides of the groups above",
               "hparams_search": "the search space and study (required)"}


def _group_lines(command: str, helps: dict[str, str]) -> list[str]:
    """One line per group of ``conf/<command>.yaml``'s defaults list: its default and its options."""
    import yaml

    from copacc.paths import CONF_DIR
    root = yaml.safe_load((CONF_DIR / f"{command}.yaml").read_text())
    out = []
    for entry in root.get("defaults", []):
        if not isinstance(entry, dict):
            continue
        (name, default), = entry.items()
        folder = CONF_DIR / name
        files = folder.rglob("*.yaml") if name == "experiment" else folder.glob("*.yaml")   # experiment=baseline/gpr
        options = sorted(str(p.relative_to(folder).with_suffix("")) for p in files)
        shown = ", ".join(options[:12]) + (f", ... ({len(options)} in all)" if len(options) > 12 else "")
        out.append(f"  {name}={default if default is not None else 'null'}  [{shown}]  "
                   f"{helps.get(name) or _GROUP_HELP.get(name, '')}")
    return out


def help_text(command: str) -> str:
    """The ``--help`` of a command, read from its schema: what it does, every root key and group."""
    schema = COMMANDS[command]
    doc = (schema.__doc__ or "").strip().splitlines()[0]
    lines = [doc, "", "== Root keys (key=value; checked: a wrong type or an unknown key stops before any work) =="]
    groups = []
    for f in dataclasses.fields(schema):
        md = f.metadata
        if md.get("group"):
            groups.append(f)
            continue
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        rule = f", >= {md['low']}" if md.get("low") is not None else ""
        rule += {"dir": ", an existing folder", "file": ", an existing file"}.get(md.get("path") or "", "")
        shown = "null" if default is None else str(default).lower() if isinstance(default, bool) else default
        lines.append(f"  {f.name}={shown}  ({_type_name(f.type)}{rule}) {md['help']}")
    group_lines = _group_lines(command, {("data" if f.name == "twin" else f.name): f.metadata["help"] for f in groups})
    if group_lines:
        lines += ["", "== Config groups (group=option; their keys: group.key=value) ==", *group_lines]
    return "\n".join(lines)
