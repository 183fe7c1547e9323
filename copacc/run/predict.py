"""The prediction task: a logged model's profiles for every event of a new drive (``copacc.cli.predict``).

:func:`run_prediction` loads a model logged by the train app (``predict.model``: an MLflow model URI or a
model folder, through :func:`copacc.tracking.load_predictor`, which checks the files against the hashes
recorded when the model was logged), takes the configured data exactly as every other app does
(:func:`copacc.run.data.get_eventset`: ``eventset=<folder>``, ``logs=… channels=…``, or the twin), checks
that the EventSet is what the model reads (:func:`check_compatible`), predicts every event through the
logged pyfunc and writes into the output folder (``predict.out``; default the Hydra run folder):

* ``predictions.parquet`` — one row per event (:func:`predictions_table`): ids, mode, times, the
  normalised time ``tau`` of the L profile points and the same points in seconds after t0
  (``time_s = tau * duration_s``, the event's own duration: a predicted profile has none of its own),
  ``predicted`` and ``actual`` (the executed profile), ``scored`` and the per-event profile metrics of
  the scored events;
* ``metrics.json`` — the protocol's profile metrics (:data:`copacc.evaluate.metrics.PROFILE_METRICS`,
  means over events) on the events whose mode is one of ``protocol.train_modes`` (manual, override):
  the modes whose executed profile is the driver's own. An ACC-executed event (forced or accepted ACC)
  is predicted but not scored; a drive without a scored event says so (``n_events: 0`` and a ``note``),
  with no numbers;
* ``predicted_vs_actual.png`` (+ ``.svg``) — ``n_examples`` events, scored ones first.

With ``predict.track`` the prediction is an MLflow run of experiment ``predict.experiment`` (tags
``source_model_uri``, ``source_run_id``; metrics ``predict/<subset>/<metric>``; the three files).

What the model expects is read from the model itself (its signature, its predictor's fitted shapes, a
window-reading model's packed input) and, where the store still has it, from its training run: the
training EventSet's feature names and window channels, whether this EventSet *is* the training data
(a warning: in-sample numbers) and which events lie outside the training contexts' range (a column and
a count: the model extrapolates there).

Examples
--------
>>> import numpy as np
>>> from copacc.data.eventset import EventSet
>>> es = EventSet.from_arrays(contexts=np.zeros((3, 11)), profiles=np.ones((3, 4)), durations_s=np.full(3, 8.0),
...                           mode=["override", "accepted_acc", "manual"], trip=["t"] * 3, driver=["d"] * 3,
...                           event=[1, 2, 3], t0=np.zeros(3), t_end=np.full(3, 8.0))
>>> scored, per, metrics = score_events(es, np.zeros((3, 4)), ["manual", "override"])
>>> scored.tolist(), metrics["predict/all/n_events"], metrics["predict/all/mse"], metrics["predict/override/mae"]
([True, False, True], 2.0, 1.0, 1.0)
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

__all__ = ["PredictConfig", "PredictError", "ModelInput", "PredictionOutcome", "predict_config", "load_model", "check_compatible",
           "score_events", "predictions_table", "run_prediction", "drive_name"]

_log = logging.getLogger("copacc.predict")
_URI_SCHEMES = ("models:/", "runs:/")


class PredictError(ValueError):
    """The model cannot be loaded, or the EventSet is not what it reads; the message names both."""


@dataclass
class PredictConfig:
    """Settings of ``copacc.cli.predict`` (``conf/predict/default.yaml``)."""

    model: str | None = None          #: MLflow model URI (models:/…, runs:/…/model) or a model folder
    out: str | None = None            #: output folder (None: the Hydra run folder)
    model_sha256: str | None = None   #: a model folder's digest (logged-model tag copacc.artifact_sha256)
    verify: bool = True               #: check the model's files against the hashes recorded at logging
    track: bool = True                #: log the prediction as an MLflow run ...
    experiment: str = "predict"       #: ... in this experiment

    def __post_init__(self) -> None:
        for key in ("model", "out", "model_sha256"):
            v = getattr(self, key)
            if v is not None and (not isinstance(v, str) or not v.strip()):
                raise ValueError(f"config key 'predict.{key}': expected a non-empty string or null, got {v!r}")
        if self.model_sha256 is not None and (len(self.model_sha256) != 64
                                              or any(c not in "0123456789abcdef" for c in self.model_sha256)):
            raise ValueError(f"config key 'predict.model_sha256': expected 64 lower-case hex digits (the logged "
                             f"model's tag copacc.artifact_sha256), got {self.model_sha256!r}")
        for key in ("verify", "track"):
            if not isinstance(getattr(self, key), bool):
                raise ValueError(f"config key 'predict.{key}': expected true or false, got {getattr(self, key)!r}")
        if not isinstance(self.experiment, str) or not self.experiment.strip():
            raise ValueError(f"config key 'predict.experiment': expected an MLflow experiment name, got {self.experiment!r}")


@dataclass
class ModelInput:
    """What a logged model reads and predicts (see :func:`load_model`); None where nothing records it."""

    uri: str
    n_features: int                                  #: context features F
    L: int | None                                    #: points of a predicted profile
    window_shape: tuple[int, int] | None = None      #: (channels, samples) of a window-reading model
    feature_names: tuple[str, ...] | None = None     #: from the training EventSet
    window_channels: tuple[str, ...] | None = None
    predictor_class: str = ""
    source_run_id: str | None = None
    train_fingerprint: str | None = None             #: the training run's dataset_fingerprint tag
    train_range: tuple[np.ndarray, np.ndarray] | None = None   #: min / max of the training contexts

    def describe(self) -> str:
        names = f" ({', '.join(self.feature_names)})" if self.feature_names else " (names not recorded)"
        win = "" if self.window_shape is None else \
            f" and context windows of {self.window_shape[0]} channels x {self.window_shape[1]} samples"
        return f"{self.n_features} context features{names}{win}"


@dataclass
class PredictionOutcome:
    """What :func:`run_prediction` did: where it wrote, the predictions, the metrics, the MLflow run."""

    out: Path
    predictions: np.ndarray                          #: (N, L)
    scored: np.ndarray                               #: (N,) bool
    metrics: dict[str, float]
    summary: dict[str, Any]                          #: the content of metrics.json
    run_id: str | None = None
    seconds: float = 0.0
    timings: dict[str, float] = field(default_factory=dict)


def _is_uri(s: str) -> bool:
    return s.startswith(_URI_SCHEMES) or "://" in s


def _width(schema: Any) -> int | None:
    """The second dimension of a one-tensor MLflow schema (None for any other schema)."""
    if schema is None:
        return None
    spec = schema.to_dict()
    if len(spec) == 1 and spec[0].get("type") == "tensor":
        shape = spec[0]["tensor-spec"]["shape"]
        return int(shape[1]) if len(shape) == 2 and int(shape[1]) > 0 else None
    return None


def load_model(pcfg: PredictConfig) -> tuple[Any, ModelInput]:
    """Load ``pcfg.model`` (integrity-checked) and read what it expects; :class:`PredictError` if it cannot."""
    from copacc import tracking
    from copacc.zoo.base import PackedInputs
    uri = pcfg.model
    if uri is None:
        raise PredictError("config key 'predict.model' (or model=… on the command line): no model given; expected an "
                           "MLflow model URI (models:/<name>@<alias>, models:/<name>/<version>, models:/<model id>, "
                           "runs:/<run id>/model) or a model folder")
    if not _is_uri(uri):
        if not (Path(uri) / "MLmodel").is_file():
            raise FileNotFoundError(f"config key 'predict.model': {uri} is neither a model URI (models:/…, runs:/…) "
                                    f"nor an MLflow model folder (no MLmodel file in it)")
        if pcfg.verify and pcfg.model_sha256 is None:
            raise PredictError(f"model folder {uri}: this store records no file hashes for a folder; give its digest "
                               f"predict.model_sha256=<the logged model's tag copacc.artifact_sha256>, or "
                               f"predict.verify=false if you trust where it came from")
    try:
        pyf = tracking.load_predictor(uri, verify=pcfg.verify, expected_sha256=pcfg.model_sha256)
    except tracking.ModelIntegrityError as err:
        raise PredictError(str(err)) from err
    except Exception as err:  # MLflow's errors (no such run / model / version) are bad input here
        hint = ""
        if uri.startswith("models:/") and ("@" in uri or uri.count("/") >= 2):
            hint = ("; for a registered model, the URI of the logged model behind the version (models:/<model id>) "
                    "or runs:/<run id>/model loads the same files")
        raise PredictError(f"model {uri!r} could not be loaded from the store {tracking.store_label()}: "
                           f"{type(err).__name__}: {err}{hint}") from err
    meta = pyf.metadata
    try:
        inner = pyf.unwrap_python_model().predictor
    except Exception:  # noqa: BLE001 - not a copacc ProfilePredictorModel: only its signature tells
        inner = None
    sig = meta.signature
    width, L = _width(None if sig is None else sig.inputs), _width(None if sig is None else sig.outputs)
    if isinstance(inner, PackedInputs):
        n_features, window_shape = int(inner.n_features), tuple(int(v) for v in inner.window_shape)
        L = L or getattr(inner.model, "L_", None)
    else:
        n_features, window_shape = width or getattr(inner, "n_features_in_", None), None
        L = L or getattr(inner, "L_", None)
        card = (meta.metadata or {}).get("copacc_card")
        if inner is None and card:   # an exported model (copacc.cli.export): its card says what it reads
            import json
            card = json.loads(card)
            n_features = n_features or len(card["input"]["features"])
            L = L or int(card["output"]["shape"][1])
    if n_features is None:
        raise PredictError(f"model {uri!r}: neither its signature nor its predictor says how many context features "
                           f"it reads (not a model logged by copacc's train app?)")
    spec = ModelInput(uri, int(n_features), None if L is None else int(L), window_shape,
                      predictor_class=str((meta.metadata or {}).get("predictor_class", "")),
                      source_run_id=meta.run_id)
    _from_training_run(spec)
    return pyf, spec


def _from_training_run(spec: ModelInput) -> None:
    """Feature names, window channels, fingerprint and context range from the model's training run, if kept."""
    from copacc import tracking
    from copacc.data.eventset import EventSet
    if not spec.source_run_id:
        return
    try:
        run = tracking.find_run(spec.source_run_id)
    except Exception:  # noqa: BLE001 - a model folder from another store: its run is not here
        _log.info("model %s: its training run %s is not in this store; feature names not checked", spec.uri,
                  spec.source_run_id)
        return
    tags, params = run.data.tags, run.data.params
    spec.train_fingerprint = tags.get(tracking.TAG_FINGERPRINT)
    folder = Path(tags.get("eventset", ""))
    if not tags.get("eventset") or not (folder / "eventset.json").is_file():
        _log.info("model %s: its training EventSet (%s) is not available; feature names not checked, only their number",
                  spec.uri, tags.get("eventset", "not recorded"))
        return
    try:
        train = EventSet.load(folder)
    except (OSError, ValueError) as err:
        _log.warning("model %s: its training EventSet %s cannot be read (%s); feature names not checked", spec.uri,
                     folder, err)
        return
    if spec.train_fingerprint and train.fingerprint != spec.train_fingerprint:
        _log.warning("model %s: %s now holds other data than the model was trained on (fingerprint %s, the run "
                     "recorded %s); feature names not checked", spec.uri, folder, train.fingerprint[:12],
                     spec.train_fingerprint[:12])
        return
    spec.feature_names, spec.window_channels = tuple(train.feature_names), tuple(train.window_channels)
    try:
        modes = json.loads(params.get("protocol.train_modes", "null"))
    except json.JSONDecodeError:
        modes = None
    rows = np.isin(train.mode, modes) if modes else np.ones(train.n, bool)
    if rows.any():
        spec.train_range = (train.contexts[rows].min(axis=0), train.contexts[rows].max(axis=0))


def check_compatible(spec: ModelInput, es: Any, es_dir: Path) -> None:
    """Raise :class:`PredictError` naming the model, what it expects and what the EventSet ``es`` has."""
    head = f"model {spec.uri!r} expects {spec.describe()}; the EventSet {es_dir}"
    if es.n == 0:
        raise PredictError(f"the EventSet {es_dir} has no events to predict")
    have = list(es.feature_names)
    if es.contexts.shape[1] != spec.n_features:
        raise PredictError(f"{head} has {es.contexts.shape[1]} ({', '.join(have)})")
    if spec.feature_names is not None and tuple(have) != spec.feature_names:
        missing = [f for f in spec.feature_names if f not in have]
        extra = [f for f in have if f not in spec.feature_names]
        what = f"missing {missing}, not known to the model {extra}" if missing or extra else "the same names in another order"
        raise PredictError(f"{head} has {', '.join(have)}: {what}")
    if spec.L is not None and es.L != spec.L:
        raise PredictError(f"model {spec.uri!r} predicts profiles of L = {spec.L} points; the EventSet {es_dir} has "
                           f"L = {es.L} (build it with build.profile_points={spec.L} to compare them)")
    if spec.window_shape is not None:
        if es.windows is None:
            raise PredictError(f"{head} has no context windows (build it with build.window_channels)")
        if tuple(es.windows.shape[1:]) != spec.window_shape:
            raise PredictError(f"{head} has windows of {es.windows.shape[1]} channels x {es.windows.shape[2]} samples")
        if spec.window_channels and tuple(es.window_channels) != spec.window_channels:
            raise PredictError(f"{head} has the window channels {list(es.window_channels)}, the model "
                               f"{list(spec.window_channels)}")


def score_events(es: Any, A_hat: np.ndarray, modes: Sequence[str]) -> tuple[np.ndarray, dict[str, np.ndarray],
                                                                             dict[str, float]]:
    """The scored events (mode in ``modes``, finite profile), their per-event metrics and the means.

    Means are ``predict/<subset>/<metric>`` over subset ``all`` (every scored event) and each mode of
    ``modes``, as the protocol's ``test/<subset>/<metric>``; ``predict/<subset>/n_events`` counts them
    (0 and no metric when a subset is empty).
    """
    from copacc.evaluate.metrics import PROFILE_METRICS, profile_metrics
    scored = np.isin(es.mode, list(modes)) & np.isfinite(es.profiles).all(axis=1)
    idx = np.flatnonzero(scored)
    per = profile_metrics(es.profiles[idx], A_hat[idx], es.durations_s[idx]) if len(idx) else {}
    metrics: dict[str, float] = {}
    for subset in ("all", *modes):
        msk = np.ones(len(idx), bool) if subset == "all" else es.mode[idx] == subset
        metrics[f"predict/{subset}/n_events"] = float(msk.sum())
        if msk.any():
            for m in PROFILE_METRICS:
                v = per[m][msk]
                metrics[f"predict/{subset}/{m}"] = float(np.nanmean(v)) if np.isfinite(v).any() else float("nan")
    return scored, per, metrics


def _outside(spec: ModelInput, es: Any) -> list[str] | None:
    """Per event, the features outside the training contexts' [min, max] ("" if none; None if unknown)."""
    if spec.train_range is None:
        return None
    lo, hi = spec.train_range
    out = (es.contexts < lo) | (es.contexts > hi)
    return [",".join(f for f, o in zip(es.feature_names, row) if o) for row in out]


def predictions_table(es: Any, A_hat: np.ndarray, scored: np.ndarray, per: dict[str, np.ndarray],
                      outside: list[str] | None = None, metadata: dict[str, str] | None = None) -> Any:
    """One row per event (module docstring) as a pyarrow Table; profiles as fixed-size float64 lists."""
    import pyarrow as pa
    L = A_hat.shape[1]
    tau = np.linspace(0.0, 1.0, L)

    def lists(M: np.ndarray) -> Any:
        return pa.FixedSizeListArray.from_arrays(pa.array(np.ascontiguousarray(M, np.float64).ravel()), L)
    cols: dict[str, Any] = {"trip": pa.array(es.trip), "driver": pa.array(es.driver), "event": pa.array(es.event),
                            "mode": pa.array(es.mode), "t0": pa.array(es.t0), "t_end": pa.array(es.t_end),
                            "duration_s": pa.array(es.durations_s), "scored": pa.array(scored)}
    if outside is not None:
        cols["outside_training_range"] = pa.array(outside)
    cols.update({"tau": lists(np.tile(tau, (es.n, 1))), "time_s": lists(tau[None, :] * es.durations_s[:, None]),
                 "predicted": lists(A_hat), "actual": lists(es.profiles)})
    for m, v in per.items():
        col = np.full(es.n, np.nan)
        col[scored] = v
        cols[m] = pa.array(col)
    tab = pa.table(cols)
    return tab.replace_schema_metadata({f"copacc.{k}": str(v) for k, v in (metadata or {}).items()})


def _examples(es: Any, scored: np.ndarray, n: int) -> np.ndarray:
    """Up to ``n`` events for the figure: scored ones first, one mode after the other."""
    order: list[int] = []
    for group in (np.flatnonzero(scored), np.flatnonzero(~scored)):
        queues = [list(group[es.mode[group] == m]) for m in sorted(set(es.mode[group]), reverse=True)]
        while any(queues) and len(order) < n:
            order += [q.pop(0) for q in queues if q][: n - len(order)]
    return np.asarray(order, int)


def _json_safe(d: dict[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def _summary(spec: ModelInput, es: Any, es_dir: Path, modes: Sequence[str], metrics: dict[str, float],
             outside: list[str] | None) -> dict[str, Any]:
    n = int(metrics["predict/all/n_events"])
    subsets = {s: _json_safe({k.split("/")[2]: (int(v) if k.endswith("/n_events") else v)
                              for k, v in metrics.items() if k.split("/")[1] == s}) for s in ("all", *modes)}
    out: dict[str, Any] = {"model": spec.uri, "predictor_class": spec.predictor_class,
                           "source_run_id": spec.source_run_id, "eventset": str(es_dir),
                           "eventset_fingerprint": es.fingerprint, "n_predicted": int(es.n),
                           "scored_modes": list(modes), "n_events": n, "subsets": subsets,
                           "in_sample": None if spec.train_fingerprint is None else es.fingerprint == spec.train_fingerprint,
                           "n_outside_training_range": None if outside is None else sum(bool(o) for o in outside)}
    if n == 0:
        counts = {str(k): int(v) for k, v in zip(*np.unique(es.mode, return_counts=True))}
        out["note"] = (f"no event of the modes {list(modes)} (protocol.train_modes) in this EventSet (it has {counts}): "
                       f"no profile the driver executed to score the predictions against, so no metrics")
    return out


def _write_summary(summary: dict[str, Any], out: Path) -> Path:
    path = out / "metrics.json"
    path.write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    return path


def _data_identity(cfg: DictConfig, ds: Any, es: Any, es_dir: Path) -> dict[str, Any]:
    source = "twin" if ds is not None else ("eventset" if cfg.get("eventset") else "logs")
    ident = {"source": source, "eventset": str(es_dir), "fingerprint": es.fingerprint}
    if ds is not None:
        ident["twin_fingerprint"] = ds.fingerprint
    return ident


def predict_config(cfg: DictConfig) -> PredictConfig:
    """``cfg.predict`` as a :class:`PredictConfig` (a bad value raises the ValueError naming its key)."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate
    try:
        return instantiate(cfg.predict)
    except InstantiationException as err:
        if isinstance(err.__cause__, ValueError):
            raise err.__cause__ from None
        raise ValueError(f"config group 'predict' could not be built: {err}") from None


def run_prediction(cfg: DictConfig, run_dir: Path | None = None) -> PredictionOutcome:
    """Load the model, take the data, check, predict, score, write and (``predict.track``) log (module docstring)."""
    from hydra.utils import instantiate

    from copacc import plots
    from copacc.app_configs import check_config
    from copacc.run.data import get_eventset
    from copacc.zoo.base import pack_inputs

    check_config(cfg)
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    pcfg, modes = predict_config(cfg), list(instantiate(cfg.protocol).train_modes)
    pyf, spec = load_model(pcfg)            # before the data: a wrong URI costs no simulation
    timings["model"] = time.perf_counter() - t_start
    t = time.perf_counter()
    es, ds, es_dir = get_eventset(cfg)
    timings["data"] = time.perf_counter() - t
    check_compatible(spec, es, es_dir)
    if spec.train_fingerprint == es.fingerprint:
        _log.warning("the EventSet %s is the data model %s was trained on: the metrics include its training events",
                     es_dir, spec.uri)
    t = time.perf_counter()
    X = es.contexts if spec.window_shape is None else pack_inputs(es.contexts, es.windows)
    out = pyf.predict(X)
    if isinstance(out, dict):      # an exported model (MLflow onnx flavour): its named outputs
        out = out["profiles"]
    A_hat = np.asarray(out, np.float64)
    if A_hat.shape != (es.n, es.L):
        raise RuntimeError(f"model {spec.uri!r} returned predictions of shape {A_hat.shape}, expected {(es.n, es.L)}")
    timings["predict"] = time.perf_counter() - t
    scored, per, metrics = score_events(es, A_hat, modes)
    outside = _outside(spec, es)
    summary = _summary(spec, es, es_dir, modes, metrics, outside)
    out = Path(pcfg.out) if pcfg.out else Path(run_dir) if run_dir is not None else Path("outputs") / "predict"
    out.mkdir(parents=True, exist_ok=True)
    import pyarrow.parquet as pq
    meta = {"model_uri": spec.uri, "eventset": str(es_dir), "eventset_fingerprint": es.fingerprint}
    pq.write_table(predictions_table(es, A_hat, scored, per, outside, meta), out / "predictions.parquet",
                   compression="zstd")
    caption = f"predict · {spec.uri} · {es_dir.name}"
    fig = None
    if int(cfg.get("n_examples", 4)) > 0:
        idx = _examples(es, scored, int(cfg.get("n_examples", 4)))
        titles = [f"{es.trip[i]} #{es.event[i]} · {es.mode[i]}" + ("" if scored[i] else " (ACC, not scored)")
                  for i in idx]
        with plots.captioned(caption):
            fig = plots.plot_reconstruction(es.profiles[idx], {"predicted": A_hat[idx]}, es.durations_s[idx], titles,
                                            out / "predicted_vs_actual.png")
    n = summary["n_events"]
    if n == 0:
        _log.warning("%s", summary["note"])
    if summary["n_outside_training_range"]:
        _log.info("%d of %d events have a context feature outside [min, max] of the model's training contexts "
                  "(column outside_training_range): the model extrapolates there", summary["n_outside_training_range"], es.n)
    if pcfg.track:
        timings["total"] = time.perf_counter() - t_start
        run_id = _track(cfg, pcfg, spec, es, ds, es_dir, {**metrics, **{f"time/{k}_s": v for k, v in timings.items()}},
                        summary, out, fig, run_dir, modes)
    else:
        run_id = None
        _write_summary(summary, out)
    seconds = time.perf_counter() - t_start
    _log.info("predicted %d events of %s with %s (%s); scored %d (%s)%s; wrote %s in %.1f s", es.n, es_dir, spec.uri,
              spec.predictor_class.rsplit(".", 1)[-1] or "?", n, "/".join(modes),
              f": MSE {metrics['predict/all/mse']:.4g}, MAE {metrics['predict/all/mae']:.4g} m/s²" if n else "",
              out, seconds)
    return PredictionOutcome(out, A_hat, scored, metrics, summary, run_id, seconds, timings)


def drive_name(es_dir: Path, ds: Any = None, seed: Any = None) -> str:
    """What a prediction run calls its drive: the twin's data set and seed, or the logs' EventSet folder.

    Two twin seeds share the EventSet folder's name (``eventset-<build key>``, inside each data set's
    own folder), so the twin's drive is named by its data set folder and seed.

    Examples
    --------
    >>> drive_name(Path("cache/twin-5fd0a532/eventset-bbf37d09"), ds=object(), seed=1)
    'twin seed 1 (twin-5fd0a532)'
    >>> drive_name(Path("/data/car/eventset-logs-1a2b"))
    'eventset-logs-1a2b'
    """
    if ds is not None:
        return f"twin seed {seed} ({Path(es_dir).parent.name})"
    return Path(es_dir).name


def _track(cfg: DictConfig, pcfg: PredictConfig, spec: ModelInput, es: Any, ds: Any, es_dir: Path,
           metrics: dict[str, float], summary: dict[str, Any], out: Path, fig: Path | None, run_dir: Path | None,
           modes: Sequence[str]) -> str:
    from copacc import tracking
    family = spec.predictor_class.rsplit(".", 1)[-1] or "unknown"
    tags = {**tracking.standard_tags(es.fingerprint, family), "task": "predict", "source_model_uri": spec.uri,
            "source_run_id": spec.source_run_id, "eventset": str(es_dir),
            "in_sample": None if summary["in_sample"] is None else str(summary["in_sample"]).lower()}
    drive = drive_name(es_dir, ds, OmegaConf.select(cfg, "seed"))
    tags["drive"] = drive
    with tracking.start_run(pcfg.experiment, run_name=f"predict · {drive} · {family}", tags=tags) as active:
        tracking.log_params({"predict": dataclasses.asdict(pcfg), "protocol": {"train_modes": list(modes)},
                             "seed": OmegaConf.select(cfg, "seed"), "data": _data_identity(cfg, ds, es, es_dir)})
        tracking.log_dataset(es.table(), name=drive, digest=es.fingerprint, source=str(es_dir), context="prediction")
        tracking.log_metrics(metrics)
        tracking.log_file(out / "predictions.parquet", "tables")
        if fig is not None:
            tracking.log_figure(fig)
        hydra_dir = None if run_dir is None else Path(run_dir) / ".hydra"
        if hydra_dir is not None and hydra_dir.is_dir():
            tracking.log_dir(hydra_dir, ".hydra")
        summary["run_id"] = active.info.run_id
        tracking.log_file(_write_summary(summary, out))
        return active.info.run_id
