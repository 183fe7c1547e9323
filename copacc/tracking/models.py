"""Logged models: the pyfunc wrapper of a ProfilePredictor, its requirements, logging and loading."""

from __future__ import annotations

import hashlib
import json
import tempfile
from collections.abc import Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cloudpickle
import mlflow
import mlflow.pyfunc
import numpy as np

if TYPE_CHECKING:
    from mlflow.pyfunc import PyFuncModel

from copacc.tracking.runs import quiet_schema_warnings
from copacc.tracking.store import _MODEL_REQUIREMENTS, _PREDICTOR_ARTIFACT

__all__ = [
    "ProfilePredictorModel", "pip_requirements", "log_predictor", "load_predictor", "artifact_manifest",
    "ModelIntegrityError", "TAG_MODEL_SHA256", "TAG_MODEL_MANIFEST",
]

#: logged-model tags (in the tracking database, apart from the artifact files they describe)
TAG_MODEL_SHA256 = "copacc.artifact_sha256"
TAG_MODEL_MANIFEST = "copacc.artifact_manifest"


class ModelIntegrityError(RuntimeError):
    """A logged model's files differ from what was recorded when it was logged (or nothing was recorded)."""


# --------------------------------------------------------------------------------------------
# models
# --------------------------------------------------------------------------------------------
def _as_matrix(model_input: Any) -> np.ndarray:
    if hasattr(model_input, "to_numpy"):  # pandas DataFrame / Series
        model_input = model_input.to_numpy()
    X = np.asarray(model_input, dtype=np.float64)
    return X.reshape(1, -1) if X.ndim == 1 else X


class ProfilePredictorModel(mlflow.pyfunc.PythonModel):
    """MLflow pyfunc wrapper of any fitted object with ``predict(X: ndarray) -> ndarray``.

    The wrapped predictor is the model artifact ``predictor`` (a cloudpickle file), loaded in
    :meth:`load_context`. The wrapper itself is stateless and logged as MLflow "models from
    code" (a three-line script that builds it from :mod:`copacc.tracking` at load time), so no
    pickle of the wrapper is stored.

    Why cloudpickle rather than skops: skops' safe format only loads types declared trusted
    and refuses arbitrary classes (copacc's predictors, torch ``nn.Module`` s and tensors)
    unless every type is listed in ``trusted=``; a predictor that mixes scikit-learn and torch
    would need that list maintained by hand. cloudpickle (MLflow's own serializer for
    ``PythonModel``) handles any object. As with any pickle, load models only from stores you
    trust. Classes in importable modules are pickled *by reference*: loading a model needs
    ``copacc`` (same version; it is in the model's metadata) importable, while classes defined
    in ``__main__`` are pickled by value.

    ``predict(context, model_input)`` accepts a pandas DataFrame (one row per event, feature
    columns) or an array-like (N, D) and returns a float64 array (N, L).
    """

    def load_context(self, context) -> None:
        with open(context.artifacts[_PREDICTOR_ARTIFACT], "rb") as fh:
            self.predictor = cloudpickle.load(fh)

    # ``np.ndarray`` is one of the hints MLflow 3 derives no schema from: it silences the "add
    # type hints" warning without turning on MLflow's type-hint input validation (DataFrames
    # are accepted all the same).
    def predict(self, context, model_input: np.ndarray, params: dict | None = None) -> np.ndarray:
        y = np.asarray(self.predictor.predict(_as_matrix(model_input)), dtype=np.float64)
        return y.reshape(-1, 1) if y.ndim == 1 else y


#: the model script of a logged predictor (MLflow "models from code"): the wrapper is rebuilt
#: from copacc at load time instead of being unpickled.
_MODEL_CODE = """\
import mlflow

from copacc.tracking import ProfilePredictorModel

mlflow.models.set_model(ProfilePredictorModel())
"""


def _pinned(dist: str) -> str | None:
    try:
        v = version(dist)
    except PackageNotFoundError:
        return None
    # drop a local version label (torch "2.13.0+cpu") so the pin is installable from PyPI,
    # as MLflow's own requirement pinning does
    return f"{dist}=={v.split('+', 1)[0]}"


def pip_requirements(extra: Sequence[str] = ()) -> list[str]:
    """Pinned pip requirements of a logged predictor (installed versions, via importlib.metadata).

    Passing them explicitly spares ``log_model`` the 4–7 s of requirement inference.

    Parameters
    ----------
    extra : sequence of str
        Further requirements (e.g. ``["xgboost==2.1.4"]``) for predictors that need them.

    Examples
    --------
    >>> [r.split("==")[0] for r in pip_requirements()]
    ['mlflow', 'numpy', 'pandas', 'scikit-learn', 'torch', 'cloudpickle']
    """
    reqs = [_pinned(d) for d in ("mlflow", *_MODEL_REQUIREMENTS)]
    return [r for r in reqs if r] + list(extra)


def log_predictor(predictor: Any, name: str = "model", input_example: Any = None,
                  extra_pip_requirements: Sequence[str] = ()) -> str:
    """Log a fitted predictor as an MLflow pyfunc model (see :class:`ProfilePredictorModel`).

    Call inside :func:`start_run`: the model is linked to the active run (in MLflow 3 a model
    is a *logged model* of its own, shown in the run's "Logged models").

    Parameters
    ----------
    predictor : object
        Anything with ``predict(X: ndarray (N, D)) -> ndarray (N, L)``, picklable by cloudpickle.
    name : str
        Model name within the run.
    input_example : DataFrame or ndarray, optional
        A few input rows; MLflow stores them and infers the model signature from them (this
        runs the model once at logging time).
    extra_pip_requirements : sequence of str
        Requirements beyond :func:`pip_requirements`.

    Returns
    -------
    str
        The model URI (``models:/<model_id>``), for :func:`load_predictor`.

    Examples
    --------
    >>> with start_run("demo"):                                         # doctest: +SKIP
    ...     uri = log_predictor(fitted, input_example=X[:3])
    >>> load_predictor(uri).predict(X)                                  # doctest: +SKIP
    """
    from copacc import __version__

    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / f"{_PREDICTOR_ARTIFACT}.pkl"
        with open(p, "wb") as fh:
            cloudpickle.dump(predictor, fh)
        code = Path(tmp) / "copacc_model.py"  # "models from code": MLflow stores this script, not a pickle
        code.write_text(_MODEL_CODE)
        with quiet_schema_warnings():
            info = mlflow.pyfunc.log_model(
                name=name,
                python_model=str(code),
                artifacts={_PREDICTOR_ARTIFACT: str(p)},
                pip_requirements=pip_requirements(extra_pip_requirements),
                input_example=input_example,
                metadata={"copacc_version": __version__, "predictor_class":
                          f"{type(predictor).__module__}.{type(predictor).__qualname__}"},
            )
    _record_manifest(info.model_uri)
    return info.model_uri


def artifact_manifest(folder: Path) -> dict[str, str]:
    """SHA-256 of every file of a model folder, by path relative to it (``/``-separated).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = (Path(d) / "a.txt").write_text("x")
    ...     artifact_manifest(Path(d))
    {'a.txt': '2d711642b726b04401627ca9fbac32f5c8530fb1903cc4db02258717921a4881'}
    """
    folder = Path(folder)
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _digest(manifest: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(manifest, sort_keys=True).encode()).hexdigest()


def _record_manifest(model_uri: str) -> str:
    """Hash the logged model's files (as the store holds them) and record it on the logged model."""
    from copacc.tracking.runs import _client
    model_id = model_uri.removeprefix("models:/")
    with tempfile.TemporaryDirectory() as tmp:
        local = mlflow.artifacts.download_artifacts(artifact_uri=model_uri, dst_path=tmp)
        manifest = artifact_manifest(Path(local))
    digest = _digest(manifest)
    _client().set_logged_model_tags(model_id, {TAG_MODEL_SHA256: digest, TAG_MODEL_MANIFEST: json.dumps(manifest)})
    return digest


def _logged_model(uri: str) -> Any:
    """The MLflow LoggedModel behind ``models:/<model id>``, ``models:/<name>/<version>``,
    ``models:/<name>@<alias>`` or ``runs:/<run id>/<name>`` (None: not a tracked model URI, or none found)."""
    from copacc.tracking.runs import _client
    client = _client()
    if uri.startswith("models:/"):
        ref = uri.removeprefix("models:/")
        if "@" in ref or "/" in ref:   # a registered model's alias or version: the logged model it points to
            if "@" in ref:
                name, alias = ref.split("@", 1)
                mv = client.get_model_version_by_alias(name, alias)
            else:
                name, version = ref.split("/", 1)
                mv = client.get_model_version(name, version)
            # MLflow 3.18's SQL registry returns model_id None; the version's source is models:/<model id>
            ref = mv.model_id or str(mv.source).removeprefix("models:/")
        return client.get_logged_model(ref)
    if uri.startswith("runs:/"):
        run_id, _, name = uri.removeprefix("runs:/").partition("/")
        run = client.get_run(run_id)
        found = client.search_logged_models(experiment_ids=[run.info.experiment_id],
                                            filter_string=f"source_run_id = '{run_id}' AND name = '{name}'")
        return found[0] if found else None
    return None


def _recorded_manifest(uri: str) -> dict[str, str] | None:
    """The manifest recorded for the logged model behind ``uri`` (None: not a tracked model, or none recorded)."""
    model = _logged_model(uri)
    if model is None:
        return None
    text = (model.tags or {}).get(TAG_MODEL_MANIFEST)
    return None if text is None else json.loads(text)


def load_predictor(uri: str, verify: bool = True, expected_sha256: str | None = None) -> PyFuncModel:
    """Load a model logged by :func:`log_predictor`, after checking its files were not changed.

    **Loading a model runs code from the store**: the predictor is a pickle and the model script
    is Python. Load only models from stores you trust. As a guard against files changed after
    logging (a copied or shared store, a swapped ``predictor.pkl``), :func:`log_predictor` records
    the SHA-256 of every file of the model in the tracking database (logged-model tags
    ``copacc.artifact_sha256`` / ``copacc.artifact_manifest``); with ``verify=True`` the files are
    downloaded and checked against it *before anything is unpickled* — a difference raises
    :class:`ModelIntegrityError` naming the changed files. This does not protect against someone who
    can write the tracking database itself.

    Parameters
    ----------
    uri : str
        ``models:/<model_id>``, ``runs:/<run_id>/<name>``, ``models:/<name>/<version>`` or a local
        folder. Call :func:`setup` first (or have a run active) so MLflow uses copacc's store.
    verify : bool
        Check the files against the recorded hashes (default). ``False`` loads without a check.
    expected_sha256 : str, optional
        The model's digest (``copacc.artifact_sha256``) for a model with no record in this store
        (a local folder); overrides the recorded one.

    Raises
    ------
    ModelIntegrityError
        The files differ from the record, or ``verify=True`` and there is nothing to check against.
    """
    if not verify:
        return mlflow.pyfunc.load_model(uri)
    recorded = None if expected_sha256 else _recorded_manifest(uri)
    if expected_sha256 is None and recorded is None:
        raise ModelIntegrityError(
            f"model {uri!r}: no file hashes are recorded for it in this store (logged by another tool or copacc "
            "version, or not a tracked model); pass expected_sha256=<digest>, or verify=False if you trust its source")
    with tempfile.TemporaryDirectory(prefix="copacc-model-") as tmp:
        local = Path(mlflow.artifacts.download_artifacts(artifact_uri=uri, dst_path=tmp)) \
            if uri.startswith(("models:/", "runs:/")) or "://" in uri else Path(uri)
        manifest = artifact_manifest(local)
        want = expected_sha256 or _digest(recorded)
        if _digest(manifest) != want:
            changed = sorted(k for k in set(manifest) | set(recorded or {})
                             if manifest.get(k) != (recorded or {}).get(k))
            raise ModelIntegrityError(
                f"model {uri!r}: its files differ from the hashes recorded when it was logged"
                + (f" (changed, added or removed: {', '.join(changed)})" if recorded else "")
                + " — modified after logging, so it is not loaded (verify=False loads it anyway: only if you "
                "trust its source)")
        return mlflow.pyfunc.load_model(str(local))   # the checked copy: unpickled while it still exists


