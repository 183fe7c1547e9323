"""The root config checked before any work: every bad value named by its key, with what was expected.

:func:`check_root_config` runs first in every task (train, EventSet, twin, detection): a seed that is
not a non-negative integer, a worker count below 1, a path that does not exist, or a switch that is
not a boolean stops the task with a :class:`ConfigError` (a ``ValueError``) such as::

    config key 'seed': expected an integer >= 0 (the root seed of numpy's generators), got 'abc' (str)

instead of a traceback from deep inside numpy, and before a cache folder is touched. The twin's own
keys are checked where they are declared (:mod:`copacc.data.twin.config`).

Examples
--------
>>> from omegaconf import OmegaConf
>>> check_root_config(OmegaConf.create({"seed": 3, "n_jobs": 2}))
>>> check_root_config(OmegaConf.create({"seed": -1}))
Traceback (most recent call last):
...
copacc.run.checks.ConfigError: config key 'seed': expected an integer >= 0 (the root seed of numpy's generators), got -1 (int)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

__all__ = ["ConfigError", "check_root_config"]


class ConfigError(ValueError):
    """A config value that cannot be used; the message names the key."""


def _bad(key: str, expected: str, value: Any) -> ConfigError:
    return ConfigError(f"config key {key!r}: expected {expected}, got {value!r} ({type(value).__name__})")


def _int(cfg: DictConfig, key: str, low: int, what: str) -> None:
    if key not in cfg:
        return
    v = OmegaConf.select(cfg, key, throw_on_missing=False)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise _bad(key, f"an integer >= {low} ({what})", v)


def _bool(cfg: DictConfig, key: str) -> None:
    if key in cfg and not isinstance(cfg[key], bool):
        raise _bad(key, "true or false", cfg[key])


def _path(cfg: DictConfig, key: str, kind: str) -> None:
    v = cfg.get(key)
    if v is None:
        return
    if not isinstance(v, str) or not v.strip():
        raise _bad(key, "a path", v)
    p = Path(v)
    if kind == "file" and not p.is_file():
        raise ConfigError(f"config key {key!r}: file {p} does not exist" + (" (it is a folder)" if p.is_dir() else ""))
    if kind == "dir" and not p.is_dir():
        raise ConfigError(f"config key {key!r}: folder {p} does not exist" + (" (it is a file)" if p.is_file() else ""))
    if kind == "writable-dir" and p.exists() and not p.is_dir():
        raise ConfigError(f"config key {key!r}: {p} is a file, a folder is needed")


def check_root_config(cfg: DictConfig) -> None:
    """Check the root keys of a task's config (see the module docstring); raises :class:`ConfigError`."""
    _int(cfg, "seed", 0, "the root seed of numpy's generators")
    _int(cfg, "n_jobs", 1, "worker processes")
    for key in ("n_examples", "n_figures"):
        _int(cfg, key, 0, "a count")
    for key in ("progress", "force", "reuse", "report", "downstream"):
        _bool(cfg, key)
    name = cfg.get("experiment_name")
    if "experiment_name" in cfg and (not isinstance(name, str) or not name.strip()):
        raise _bad("experiment_name", "a non-empty MLflow experiment name", name)
    for key in ("cache_dir", "out_dir", "eventset_out", "detect_out"):
        _path(cfg, key, "writable-dir")
    _path(cfg, "logs", "dir")
    _path(cfg, "eventset", "dir")
    for key in ("annotations", "trips"):
        _path(cfg, key, "file")
    ch = cfg.get("channels")
    if isinstance(ch, str) and (ch.endswith((".yaml", ".yml")) or "/" in ch):
        _path(cfg, "channels", "file")
