"""Runs: start, create, end, find; params, metrics and tags."""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
import time
import traceback
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import mlflow
import mlflow.pyfunc
import numpy as np
from mlflow import MlflowClient
from mlflow.entities import Metric, Param
from mlflow.exceptions import MlflowException

if TYPE_CHECKING:
    import pandas as pd
    from mlflow import ActiveRun

from copacc.tracking.lifecycle import TAG_KILLED_BY, TAG_PROCESS, fail_pending_models, process_tag
from copacc.tracking.secrets import mask_credentials
from copacc.tracking.store import (
    _ERROR_TAG_LENGTH,
    _METRICS_PER_BATCH,
    _PARAMS_PER_BATCH,
    MAX_PARAM_VALUE_LENGTH,
    MAX_TAG_VALUE_LENGTH,
    TAG_ERROR,
    TAG_FAMILY,
    TAG_FINGERPRINT,
    TAG_GIT_COMMIT,
    TAG_VERSION,
    TRUNCATION_SUFFIX,
    _log,
    point_mlflow,
    setup,
    tracking_uri,
)

__all__ = [
    "flatten", "start_run", "create_run", "end_run", "reopen_run", "child_runs", "runs_frame", "set_tags",
    "log_params", "readable_params", "log_metrics", "log_child_runs", "standard_tags", "find_runs", "find_run", "log_history", "log_dataset",
]


# --------------------------------------------------------------------------------------------
# params, metrics, tags
# --------------------------------------------------------------------------------------------
def _truncate(value: str, limit: int) -> str:
    if len(value) <= limit:
        return value
    return value[: limit - len(TRUNCATION_SUFFIX)] + TRUNCATION_SUFFIX


def _plain(obj: Any) -> Any:
    """Mappings and sequences (also OmegaConf containers) as dicts and lists, for JSON."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (str, bytes)):
        return obj
    if isinstance(obj, (Sequence, set, frozenset, np.ndarray)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def flatten(cfg: Mapping, prefix: str = "", sep: str = ".") -> dict[str, str]:
    """Flatten a nested configuration into MLflow params.

    Nested mappings give ``a.b.c`` keys; lists (and other sequences) become JSON strings; every
    other value becomes ``str(value)``. Values longer than MLflow's limit (6000 characters) are
    cut and end with ``"…[truncated]"``. An empty nested mapping is kept as ``"{}"``.

    Parameters
    ----------
    cfg : Mapping
        The configuration (a dict, or an OmegaConf ``DictConfig``).
    prefix : str
        Prepended to every key (with ``sep``).
    sep : str
        Key separator.

    Returns
    -------
    dict of str to str

    Examples
    --------
    >>> flatten({"a": {"b": 1, "c": [1, 2]}, "d": None})
    {'a.b': '1', 'a.c': '[1, 2]', 'd': 'None'}
    >>> flatten({"x": {"y": True}}, prefix="cfg", sep="/")
    {'cfg/x/y': 'True'}
    >>> v = flatten({"s": "x" * 7000})["s"]
    >>> len(v), v.endswith("…[truncated]")
    (6000, True)
    """
    out: dict[str, str] = {}
    for k, v in cfg.items():
        key = f"{prefix}{sep}{k}" if prefix else str(k)
        if isinstance(v, Mapping):
            if len(v):
                out.update(flatten(v, key, sep))
            else:
                out[key] = "{}"
            continue
        if isinstance(v, (str, bytes)):
            s = v if isinstance(v, str) else v.decode(errors="replace")
        elif isinstance(v, (Sequence, set, frozenset, np.ndarray)):
            s = json.dumps(_plain(v), default=str)
        else:
            s = str(v)
        out[key] = _truncate(mask_credentials(s), MAX_PARAM_VALUE_LENGTH)
    return out


def _client() -> MlflowClient:
    """A client of copacc's store; MLflow's global tracking URI is pointed there too, because some of
    its calls (downloading ``runs:/`` artifacts) resolve runs through the global URI, not the client's."""
    return MlflowClient(point_mlflow())


def _run_id(run_id: str | None) -> str:
    if run_id is not None:
        return run_id
    run = mlflow.active_run()
    if run is None:
        raise RuntimeError("no active MLflow run: call inside `with copacc.tracking.start_run(...)`")
    return run.info.run_id


def _str_tags(tags: Mapping[str, Any] | None) -> dict[str, str]:
    return {str(k): _truncate(mask_credentials(str(v)), MAX_TAG_VALUE_LENGTH) for k, v in (tags or {}).items()
            if v is not None}


def _end(run_id: str, status: str) -> None:
    """End ``run_id`` (and any run left open above it in the active-run stack)."""
    while (active := mlflow.active_run()) is not None and active.info.run_id != run_id:
        _log.warning("ending run %s left open inside run %s", active.info.run_id, run_id)
        mlflow.end_run(status)
    if (active := mlflow.active_run()) is not None and active.info.run_id == run_id:
        mlflow.end_run(status)
    else:  # pragma: no cover - the block ended our run itself: keep its status unless still running
        client = _client()
        if client.get_run(run_id).info.status == "RUNNING":
            client.set_terminated(run_id, status)


@contextlib.contextmanager
def start_run(experiment: str, run_name: str | None = None, tags: Mapping[str, Any] | None = None,
              parent_run_id: str | None = None, nested: bool = False) -> Iterator[ActiveRun]:
    """Run a block inside an MLflow run of ``experiment``.

    Calls :func:`setup`, starts the run with ``tags`` and ends it ``FINISHED``. If the block
    raises, the run gets the tag ``error`` (``"<ExceptionType>: <message>"``, truncated) and the
    artifact ``error.txt`` (the traceback), ends ``FAILED`` (``KILLED`` on ``KeyboardInterrupt``)
    and the exception propagates.

    Child runs: ``nested=True`` inside another run's block nests under it; ``parent_run_id``
    nests under any run, also one from another process (a sweep's parent run, whose id the jobs
    receive), through the tag ``mlflow.parentRunId``. The UI groups children under their parent.

    Parameters
    ----------
    experiment : str
        Experiment name (created if missing).
    run_name : str, optional
        Display name of the run (MLflow makes one up if omitted).
    tags : mapping, optional
        Run tags (values made strings), e.g. :func:`standard_tags`.
    parent_run_id : str, optional
        Id of the parent run. If a run is active in this process it must be that run.
    nested : bool
        Nest under the active run of this process.

    Yields
    ------
    mlflow.ActiveRun

    Examples
    --------
    >>> with start_run("demo", run_name="sweep") as parent:               # doctest: +SKIP
    ...     log_params({"model": {"alpha": 1.0}})
    ...     with start_run("demo", run_name="job-0", nested=True) as child:
    ...         log_metrics({"test/override/mse": 0.12})
    """
    exp_id = setup(experiment)
    if parent_run_id is not None and mlflow.active_run() is not None:
        nested = True  # mlflow checks that the active run is the given parent
    run_name = None if run_name is None else mask_credentials(run_name)
    tags = {TAG_PROCESS: process_tag(), **(tags or {})}
    run = mlflow.start_run(experiment_id=exp_id, run_name=run_name, tags=_str_tags(tags) or None,
                           parent_run_id=parent_run_id, nested=nested)
    run_id = run.info.run_id
    try:
        yield run
    except BaseException as exc:
        # an exception may say how its run ends (``run_status``, e.g. a pruned search trial: KILLED)
        status = getattr(exc, "run_status", None) or ("KILLED" if isinstance(exc, KeyboardInterrupt) else "FAILED")
        try:
            client = _client()
            client.set_tag(run_id, TAG_ERROR, _truncate(mask_credentials(f"{type(exc).__name__}: {exc}"),
                                                        _ERROR_TAG_LENGTH))
            client.log_text(run_id, mask_credentials("".join(traceback.format_exception(exc))), "error.txt")
            if status == "KILLED":
                client.set_tag(run_id, TAG_KILLED_BY, getattr(exc, "signal", None) or (
                    "SIGINT" if isinstance(exc, KeyboardInterrupt) else type(exc).__name__))
            fail_pending_models(run_id)     # a model logged half-way is not left PENDING
        except Exception:  # noqa: BLE001  # pragma: no cover - never hide the original exception
            _log.exception("could not record the error of run %s", run_id)
        _end(run_id, status)
        raise
    else:
        _end(run_id, "FINISHED")


def create_run(experiment: str, run_name: str | None = None, tags: Mapping[str, Any] | None = None) -> str:
    """Create a run that is *not* active in this process (a sweep's or a search's parent run).

    Children in any process join it with ``start_run(..., parent_run_id=<id>)``; end it with
    :func:`end_run`. Returns the run id.
    """
    exp_id = setup(experiment)
    run_name = None if run_name is None else mask_credentials(run_name)
    run = _client().create_run(exp_id, run_name=run_name, tags=_str_tags({TAG_PROCESS: process_tag(), **(tags or {})}))
    return run.info.run_id


def log_child_runs(experiment: str, parent_run_id: str, children: Sequence[Mapping[str, Any]]) -> list[str]:
    """Log many finished child runs of ``parent_run_id`` at once (a fleet job's drivers).

    Each child is a mapping with ``name``, ``tags``, ``metrics`` (name -> value, step 0) and optionally
    ``histories`` (name -> list of (step, value)). One client and one ``log_batch`` per child (runs
    created, filled and ended without becoming the active run), sparing the per-run setup of a
    ``start_run`` block per child. Non-finite values are skipped.

    Returns
    -------
    list of str
        The child run ids, in the order of ``children``.
    """
    exp_id = setup(experiment)
    client = _client()
    ts = int(time.time() * 1000)
    ids = []
    for ch in children:
        tags = _str_tags({TAG_PROCESS: process_tag(), "mlflow.parentRunId": parent_run_id, **(ch.get("tags") or {})})
        run = client.create_run(exp_id, run_name=mask_credentials(str(ch["name"])), tags=tags)
        rid = run.info.run_id
        batch = [Metric(str(k), float(v), ts, 0) for k, v in (ch.get("metrics") or {}).items()
                 if math.isfinite(float(v))]
        for k, hist in (ch.get("histories") or {}).items():
            batch += [Metric(str(k), float(v), ts, int(step)) for step, v in hist if math.isfinite(float(v))]
        for i in range(0, len(batch), _METRICS_PER_BATCH):
            client.log_batch(rid, metrics=batch[i: i + _METRICS_PER_BATCH])
        client.set_terminated(rid, "FINISHED")
        ids.append(rid)
    return ids


def end_run(run_id: str, status: str = "FINISHED", tags: Mapping[str, Any] | None = None) -> None:
    """Set ``tags`` on a run created by :func:`create_run` and end it with ``status``."""
    client = _client()
    for k, v in _str_tags(tags).items():
        client.set_tag(run_id, k, v)
    client.set_terminated(run_id, status)


def reopen_run(run_id: str) -> None:
    """Mark an ended run as RUNNING again (a resumed search reusing its parent run)."""
    _client().update_run(run_id, status="RUNNING")


def child_runs(experiment: str, parent_run_id: str) -> list[Any]:
    """The runs of ``experiment`` whose parent is ``parent_run_id`` (MLflow ``Run`` objects)."""
    exp_id = setup(experiment)
    return _client().search_runs([exp_id], filter_string=f"tags.mlflow.parentRunId = '{parent_run_id}'",
                                 max_results=10000)


def runs_frame(experiment: str, parent_run_id: str | None = None) -> pd.DataFrame:
    """All runs of ``experiment`` (children of ``parent_run_id`` if given) as a table.

    Columns as in ``mlflow.search_runs``: ``run_id``, ``status``, ``start_time``, ``metrics.<key>``,
    ``params.<key>``, ``tags.<key>``. Empty frame if the experiment does not exist.
    """
    import pandas as pd
    exp = MlflowClient(point_mlflow()).get_experiment_by_name(experiment)
    if exp is None:
        return pd.DataFrame()
    flt = f"tags.mlflow.parentRunId = '{parent_run_id}'" if parent_run_id else ""
    return mlflow.search_runs([exp.experiment_id], filter_string=flt, max_results=50000)


def readable_params(flat: Mapping[str, str]) -> dict[str, str]:
    """Params a person can read on a compare-plot axis: ``<node>._target_`` becomes ``<node>.class`` with
    the class's own name (every value of ``_target_`` starts ``copacc.zoo.``, which is all an axis shows),
    and Hydra's ``_convert_`` is dropped (how to build a node, not what it is).

    Examples
    --------
    >>> readable_params({"model._target_": "copacc.zoo.pipeline.HybridPredictor", "model._convert_": "all",
    ...                  "model.decoder._target_": "copacc.zoo.decoders.RidgeDecoder", "seed": "0"})
    {'model.class': 'HybridPredictor', 'model.decoder.class': 'RidgeDecoder', 'seed': '0'}
    """
    out = {}
    for k, v in flat.items():
        last = k.rsplit(".", 1)[-1]
        if last == "_convert_":
            continue
        if last == "_target_":
            out[k[: -len("_target_")] + "class"] = str(v).rsplit(".", 1)[-1]
        else:
            out[k] = v
    return out


def log_params(cfg: Mapping, run_id: str | None = None) -> None:
    """Log a (nested) configuration as params, flattened by :func:`flatten` and made readable by
    :func:`readable_params` (the full ``_target_`` paths are in the run's ``.hydra`` config artifact).

    Sent with ``MlflowClient.log_batch`` in batches of at most 100 params (MLflow's limit).
    Params are write-once: logging a key again with another value raises ``MlflowException``.

    Parameters
    ----------
    cfg : Mapping
        The configuration.
    run_id : str, optional
        Run to log to (default: the active run).
    """
    rid = _run_id(run_id)
    params = [Param(k, v) for k, v in readable_params(flatten(cfg)).items()]
    client = _client()
    for i in range(0, len(params), _PARAMS_PER_BATCH):
        client.log_batch(rid, params=params[i: i + _PARAMS_PER_BATCH])


def log_metrics(metrics: Mapping[str, float], step: int | None = None, run_id: str | None = None) -> None:
    """Log scalar metrics; non-finite or non-numeric values are skipped with a warning.

    Keys follow ``<split>/<subset>/<metric>`` (e.g. ``test/override/mse``); MLflow accepts
    ``/`` in metric names. Sent in batches of at most 1000 metrics.

    Parameters
    ----------
    metrics : Mapping of str to float
    step : int, optional
        Step of these values (default 0).
    run_id : str, optional
        Run to log to (default: the active run).
    """
    rid = _run_id(run_id)
    ts = int(time.time() * 1000)
    batch: list[Metric] = []
    for k, v in metrics.items():
        try:
            x = float(v)
        except (TypeError, ValueError):
            _log.warning("metric %r skipped: %r is not a number", k, v)
            continue
        if not math.isfinite(x):
            _log.warning("metric %r skipped: non-finite value %r", k, x)
            continue
        batch.append(Metric(str(k), x, ts, int(step or 0)))
    client = _client()
    for i in range(0, len(batch), _METRICS_PER_BATCH):
        client.log_batch(rid, metrics=batch[i: i + _METRICS_PER_BATCH])



def _git_commit() -> str:
    """The commit of the checkout copacc is imported from ("unknown" for an installed wheel)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True,
                             text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() or "unknown"


def standard_tags(dataset_fingerprint: str | None, family: str) -> dict[str, str]:
    """The tags every copacc run carries.

    Parameters
    ----------
    dataset_fingerprint : str
        Fingerprint of the EventSet the run trained on.
    family : str
        Pipeline family (e.g. ``"ridge"``).

    Returns
    -------
    dict of str to str
        ``git_commit`` (``git rev-parse HEAD`` of the project, ``"unknown"`` outside a git
        checkout; also as MLflow's ``mlflow.source.git.commit``), ``copacc_version``,
        ``dataset_fingerprint`` and ``family``.

    Examples
    --------
    >>> sorted(standard_tags("abc123", "ridge"))
    ['copacc_version', 'dataset_fingerprint', 'family', 'git_commit', 'mlflow.source.git.commit']
    """
    from copacc import __version__

    commit = _git_commit()
    tags = {TAG_GIT_COMMIT: commit, "mlflow.source.git.commit": commit, TAG_VERSION: __version__,
            TAG_FINGERPRINT: str(dataset_fingerprint), TAG_FAMILY: str(family)}
    if dataset_fingerprint is None:   # not known yet: set later with set_tags
        del tags[TAG_FINGERPRINT]
    return tags


def set_tags(tags: Mapping[str, Any], run_id: str | None = None) -> None:
    """Set tags on a run (default: the active run)."""
    rid = _run_id(run_id)
    client = _client()
    for k, v in _str_tags(tags).items():
        client.set_tag(rid, k, v)




def find_runs(experiment: str, tags: Mapping[str, str], status: str | None = "FINISHED") -> list[Any]:
    """The runs of ``experiment`` whose tags equal ``tags`` (and whose status is ``status``; None:
    any), newest first (MLflow ``Run`` objects; an empty list if the experiment does not exist)."""
    client = MlflowClient(tracking_uri())
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return []
    parts = [f"tags.`{k}` = '{str(v).replace(chr(39), '')}'" for k, v in tags.items()]
    if status is not None:
        parts.append(f"attributes.status = '{status}'")
    return client.search_runs([exp.experiment_id], filter_string=" and ".join(parts), max_results=1000,
                              order_by=["attributes.start_time DESC"])


def find_run(run_id: str) -> Any:
    """The run ``run_id`` of copacc's store (an MLflow ``Run``; raises ``MlflowException`` if there is none)."""
    return _client().get_run(run_id)


def log_history(key: str, values: Sequence[float], run_id: str | None = None) -> None:
    """Log ``values`` as the history of metric ``key`` (step 1, 2, ...; e.g. a loss per epoch).

    Non-finite values are skipped (an epoch without a validation loss).
    """
    rid = _run_id(run_id)
    ts = int(time.time() * 1000)
    batch = [Metric(key, float(v), ts, i) for i, v in enumerate(values, start=1) if math.isfinite(float(v))]
    client = _client()
    for i in range(0, len(batch), _METRICS_PER_BATCH):
        client.log_batch(rid, metrics=batch[i: i + _METRICS_PER_BATCH])


@contextlib.contextmanager
def quiet_schema_warnings() -> Iterator[None]:
    """MLflow's warnings on a data set or a model's input example that say nothing to act on: its local-file
    source class registered twice, and its hint that integer columns (ids, counts) cannot hold missing
    values (copacc's tables have none; a predictor checks its own input); shown once per run, they were
    most of a sweep's console."""
    import warnings
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The specified dataset source can be interpreted in multiple ways")
        warnings.filterwarnings("ignore", message="Hint: Inferred schema contains integer column", category=UserWarning)
        yield


def log_dataset(frame: Any, name: str, digest: str, source: str, context: str = "evaluation",
                targets: str | None = None) -> None:
    """Log a data set as an MLflow dataset input of the active run (shown in the run's "Datasets").

    Parameters
    ----------
    frame : pandas.DataFrame
        One row per event (ids, mode, the context features); MLflow stores its schema and profile.
    name : str
        Data set name (e.g. ``"twin-seed0"``).
    digest : str
        Content fingerprint (the EventSet's), so that runs on the same data share one data set.
    source : str
        Where it came from (a folder or URI).
    context : str
        How the run used it (``"training"``, ``"evaluation"``).
    targets : str, optional
        Column holding the target, if any.
    """
    from mlflow.data.pandas_dataset import from_pandas
    with quiet_schema_warnings():
        ds = from_pandas(frame, source=source, name=name, digest=digest[:36], targets=targets)
    from copacc.tracking.store import _store_lock, is_default_store
    # MLflow's SQL store checks whether the data set exists, then inserts it: two sweep jobs logging the
    # same data set at once both insert, and one fails on the UNIQUE constraint — serialise them on the
    # local store; a shared store's writers are on other machines, so there the loser retries (and
    # then finds the data set the winner inserted)
    if is_default_store():
        with _store_lock(), quiet_schema_warnings():
            mlflow.log_input(ds, context=context)
        return
    for attempt in range(4):
        try:
            with quiet_schema_warnings():
                mlflow.log_input(ds, context=context)
            return
        except MlflowException as err:
            if attempt == 3 or not any(w in str(err) for w in ("UNIQUE", "unique", "duplicate", "already exists")):
                raise
            _log.info("log_dataset: %s was inserted by another writer meanwhile; retrying", name)
            time.sleep(0.2 * (attempt + 1))
