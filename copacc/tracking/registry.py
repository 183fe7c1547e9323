"""The MLflow Model Registry of the project store, and the exported (ONNX) model of a run.

* :func:`register_model` — a logged model as a new version of the registered model
  ``copacc-<name>`` (:func:`registered_name`), with tags (data fingerprint, metrics, source run);
* :func:`set_alias` / :func:`alias_version` — aliases such as ``champion``, so that
  ``models:/copacc-<name>@champion`` names the version a team deploys;
* :func:`log_onnx_model` — an exported graph as an MLflow ``onnx``-flavour model of an existing run:
  self-contained (it loads with MLflow and onnxruntime alone, no copacc, scikit-learn or torch);
* :func:`unwrap_predictor` — the fitted copacc object inside a loaded pyfunc model.

Examples
--------
>>> registered_name("paper · decoder=ridge")
'copacc-paper_decoder_ridge'
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

__all__ = ["registered_name", "register_model", "set_alias", "alias_version", "model_versions",
           "log_onnx_model", "onnx_pip_requirements", "unwrap_predictor", "CHAMPION"]

#: the alias of the version a leaderboard found best
CHAMPION = "champion"


def registered_name(label: str) -> str:
    """``copacc-<label>`` with the characters the registry accepts (letters, digits, ``._-``)."""
    return "copacc-" + (re.sub(r"[^A-Za-z0-9._-]+", "_", label).strip("_") or "model")


def register_model(model_uri: str, name: str, tags: Mapping[str, Any] | None = None,
                   description: str | None = None) -> str:
    """Register ``model_uri`` (``models:/<model_id>`` or ``runs:/<run_id>/<name>``) as a new version of
    ``name`` (created if missing); returns the version number as a string."""
    from mlflow.exceptions import MlflowException

    from copacc.tracking.runs import _client
    client = _client()
    model = _logged_model(model_uri)
    try:
        client.create_registered_model(name)
    except MlflowException as e:
        if "already exists" not in str(e).lower() and "RESOURCE_ALREADY_EXISTS" not in str(e):
            raise
    mv = client.create_model_version(name, source=f"models:/{model.model_id}", run_id=model.source_run_id,
                                     tags={k: str(v) for k, v in (tags or {}).items()}, description=description,
                                     model_id=model.model_id)
    return str(mv.version)


def _logged_model(model_uri: str) -> Any:
    """The MLflow LoggedModel behind ``models:/<model_id>`` or ``runs:/<run_id>/<name>``."""
    from copacc.tracking.models import _logged_model as find
    if not model_uri.startswith(("models:/m-", "runs:/")):
        raise ValueError(f"{model_uri}: expected models:/<model id> or runs:/<run id>/<name>")
    model = find(model_uri)
    if model is None:
        raise ValueError(f"{model_uri}: no logged model there")
    return model


def set_alias(name: str, alias: str, version: str) -> None:
    """Point ``models:/<name>@<alias>`` at ``version`` (moved from any version it named before)."""
    from copacc.tracking.runs import _client
    _client().set_registered_model_alias(name, alias, str(version))


def alias_version(name: str, alias: str) -> Any:
    """The ModelVersion an alias names (``version``, ``run_id``, ``model_id``, ``tags``)."""
    from copacc.tracking.runs import _client
    return _client().get_model_version_by_alias(name, alias)


def model_versions(name: str) -> list[Any]:
    """Every version of a registered model, oldest first."""
    from copacc.tracking.runs import _client
    found = _client().search_model_versions(f"name = '{name}'")
    return sorted(found, key=lambda v: int(v.version))


def onnx_pip_requirements() -> list[str]:
    """What an exported model needs at load time: MLflow, onnx, onnxruntime, numpy, pandas (pinned)."""
    from copacc.tracking.models import _pinned
    return [r for r in (_pinned(d) for d in ("mlflow", "onnx", "onnxruntime", "numpy", "pandas")) if r]


def log_onnx_model(onnx_model: Any, run_id: str, name: str = "onnx_model", input_example: Any = None,
                   metadata: Mapping[str, Any] | None = None) -> str:
    """Log an ONNX graph as an ``onnx``-flavour model of the (finished) run ``run_id``; returns its URI.

    The run is reopened for the call and keeps its status *and its end time*: a run trained in 31 s
    still shows 31 s in the UI after an export (MLflow's reopening would move its end to now). The
    model's requirements are :func:`onnx_pip_requirements` only (no copacc).
    """
    import mlflow
    import mlflow.onnx

    from copacc.tracking.models import _record_manifest
    from copacc.tracking.runs import _client
    before = _client().get_run(run_id).info
    with mlflow.start_run(run_id=run_id):
        info = mlflow.onnx.log_model(onnx_model, name=name, pip_requirements=onnx_pip_requirements(),
                                     onnx_execution_providers=["CPUExecutionProvider"],
                                     input_example=input_example, metadata=dict(metadata or {}))
    _client().set_terminated(run_id, before.status, end_time=before.end_time)
    _record_manifest(info.model_uri)
    return info.model_uri


def unwrap_predictor(pyfunc_model: Any) -> Any:
    """The fitted copacc predictor inside a pyfunc model loaded by :func:`~copacc.tracking.models.load_predictor`."""
    inner = pyfunc_model.unwrap_python_model()
    if not hasattr(inner, "predictor"):
        raise TypeError(f"not a copacc predictor model: its python model is {type(inner).__name__}")
    return inner.predictor
