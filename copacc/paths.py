"""Where copacc reads and writes on disk: its shipped configs, and the folders of the user's work.

copacc never writes next to its own code, so an installed wheel works like the checkout:

* **configs** ship inside the package as ``copacc.conf`` (the checkout's top-level ``conf/``,
  mapped by ``pyproject.toml``); the Hydra apps find them through ``pkg://copacc.conf`` and
  :data:`CONF_DIR` is that folder on disk;
* the **tracking store** is ``$COPACC_MLRUNS``, else ``./mlruns`` in the current working directory
  (:func:`copacc.tracking.store_dir`);
* the **data cache** is ``$COPACC_CACHE``, else ``./data/cache`` (the root config's ``cache_dir``);
* **user configs** (the best trial of a search, your own experiment files) go to ``./conf``, which
  the apps search after the shipped configs when a command names it.

In the checkout, run from its top folder, ``./conf`` and :data:`CONF_DIR` are the same folder.

Examples
--------
>>> (CONF_DIR / "train.yaml").is_file()
True
>>> HYDRA_CONFIG_PATH
'pkg://copacc.conf'
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path

__all__ = ["CONF_DIR", "HYDRA_CONFIG_PATH", "CACHE_ENV_VAR", "user_conf_dir", "cache_dir"]

#: the ``config_path`` of every ``@hydra.main`` of copacc: the shipped configs, wherever installed.
HYDRA_CONFIG_PATH = "pkg://copacc.conf"
#: the shipped configs as a folder on disk (copacc is not importable from a zip file).
CONF_DIR = Path(str(files("copacc.conf")))
#: environment variable naming the data cache folder (default ``./data/cache``).
CACHE_ENV_VAR = "COPACC_CACHE"


def user_conf_dir() -> Path:
    """``./conf`` in the current working directory: where copacc writes configs it generates.

    Returns
    -------
    Path
        Absolute path (it need not exist).
    """
    return Path.cwd() / "conf"


def cache_dir() -> Path:
    """The data cache folder: ``$COPACC_CACHE``, else ``./data/cache``.

    The Hydra apps take the same default from the root config (``cache_dir``); benchmarks and
    notebooks use this function.

    Returns
    -------
    Path
        Absolute path (it need not exist).
    """
    env = os.environ.get(CACHE_ENV_VAR)
    return (Path(env).expanduser() if env else Path.cwd() / "data" / "cache").resolve()
