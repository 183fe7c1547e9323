"""Experiment tracking: the one module of copacc that talks to MLflow.

Everything copacc records goes through this package, so the rest of copacc never imports
:mod:`mlflow` and the store layout is decided in one place: :mod:`~copacc.tracking.store` (where
the store is, opening it, experiments), :mod:`~copacc.tracking.runs` (runs, params, metrics, tags,
finding runs, datasets), :mod:`~copacc.tracking.artifacts` (files, figures, tables, downloads) and
:mod:`~copacc.tracking.models` (the logged pyfunc model and its tamper check),
:mod:`~copacc.tracking.registry` (the Model Registry, aliases, the exported ONNX model of a run),
:mod:`~copacc.tracking.lifecycle` (signals, the process behind a run, runs whose process died),
:mod:`~copacc.tracking.secrets` (passwords masked before anything is written) and
:mod:`~copacc.tracking.dblock` (the lock every process of one shared database takes: first
connections, the search's parent run).

Store layout
------------
MLflow 3 keeps the plain ``./mlruns`` file store in maintenance mode, so runs are kept in a
SQLite database with artifacts in a folder beside it::

    <store>/mlflow.db      tracking database    (sqlite:///<store>/mlflow.db)
    <store>/artifacts/     one folder per experiment (run artifacts and logged models)

``<store>`` is ``./mlruns`` in the current working directory unless the environment variable
``COPACC_MLRUNS`` names another folder (tests point it at a temporary directory); it never
depends on where copacc is installed (:mod:`copacc.paths`). :func:`ui_command` prints the command
that opens the store in the MLflow UI.

Naming
------
* params: the flattened run configuration, ``a.b.c`` keys (:func:`flatten`);
* metrics: ``<split>/<subset>/<metric>``, e.g. ``test/override/mse``;
* tags: :func:`standard_tags` (git commit, copacc version, data set fingerprint, pipeline family);
* artifacts: ``.hydra/`` (the run's config folder), ``figures/``, ``tables/``; models are MLflow 3
  *logged models* (:func:`log_predictor`), listed under the run's "Logged models", not its
  artifacts.

Examples
--------
>>> flatten({"model": {"family": "ridge", "alpha": 1.0}, "features": ["speed", "gap"]})
{'model.family': 'ridge', 'model.alpha': '1.0', 'features': '["speed", "gap"]'}
"""

from copacc.tracking import artifacts, lifecycle, models, registry, runs, secrets, store
from copacc.tracking.artifacts import *  # noqa: F403 - the package's API is its modules' __all__
from copacc.tracking.lifecycle import *  # noqa: F403
from copacc.tracking.models import *  # noqa: F403
from copacc.tracking.registry import *  # noqa: F403
from copacc.tracking.runs import *  # noqa: F403
from copacc.tracking.secrets import *  # noqa: F403
from copacc.tracking.store import *  # noqa: F403

__all__ = [*store.__all__, *runs.__all__, *artifacts.__all__, *models.__all__, *registry.__all__, *lifecycle.__all__, *secrets.__all__]
