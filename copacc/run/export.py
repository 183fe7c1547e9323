"""The export task: a tracked run's fitted model -> one checked ONNX graph under ``models/<name>/``.

:func:`export_run` reads the run from the store (its logged model, its EventSet — the ``eventset``
tag, checked against the run's data fingerprint — and its metrics), converts the model
(:func:`copacc.export.onnx_export.to_onnx`), runs the graph on **every event of that EventSet** with
ONNX Runtime and compares it with the Python model (largest absolute difference, m/s²; above
``tolerance_mps2`` the export fails), then writes::

    models/<name>/model.onnx        the graph: contexts (N, F) float64 -> profiles (N, L) float64
    models/<name>/model_card.md     what it is, what it was trained on, how it scored, input schema
    models/<name>/model_card.json   the same, for programs

and, with ``log=True``, logs the graph to the run as a self-contained MLflow ``onnx`` model
(``onnx_model``: it loads with MLflow and onnxruntime alone) plus the card as artifacts
(``export/``) and the check as metrics (``export/max_abs_diff_mps2``, ``export/n_events_checked``).
A model that cannot be exported raises :class:`~copacc.export.onnx_export.NotExportable` naming the part.

Examples
--------
>>> default_name("paper · decoder=ridge", "0123456789abcdef")
'paper_decoder_ridge-01234567'
"""

from __future__ import annotations

import json
import logging
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ExportOutcome", "export_run", "default_name", "model_card"]

_log = logging.getLogger("copacc.export")

#: the run metrics a model card shows (when the run has them)
CARD_METRICS = ("test/override/mse", "test/override/mae", "test/override/dtw", "test/override/peak_accel_err",
                "test/all/mse", "test/override/n_events", "test/all/n_events")


@dataclass
class ExportOutcome:
    """What :func:`export_run` wrote and measured."""

    run_id: str
    name: str
    folder: Path
    model_class: str
    n_events_checked: int
    max_abs_diff_mps2: float
    onnx_bytes: int
    onnx_model_uri: str | None = None
    card: dict[str, Any] = field(default_factory=dict)


def default_name(label: str, run_id: str) -> str:
    """``<config label>-<run id[:8]>`` with file-name-safe characters."""
    return f"{re.sub(r'[^A-Za-z0-9._-]+', '_', label).strip('_') or 'model'}-{run_id[:8]}"


def model_card(run: Any, es: Any, model: Any, check: dict[str, Any]) -> dict[str, Any]:
    """The card of an exported model (JSON-serialisable): provenance, data, metrics, input schema, units."""
    from copacc import __version__
    from copacc.data.features import FEATURE_UNITS
    tags, metrics = run.data.tags, run.data.metrics
    return {
        "name": check["name"], "model_class": type(model).__name__, "format": "onnx",
        "source": {"run_id": run.info.run_id, "run_name": run.info.run_name, "experiment_id": run.info.experiment_id,
                   "config_label": tags.get("config_label", ""), "protocol": tags.get("protocol", ""),
                   "git_commit": tags.get("git_commit", ""), "copacc_version": __version__},
        "data": {"eventset_fingerprint": es.fingerprint, "n_events": int(es.n), "eventset": tags.get("eventset", "")},
        "metrics": {k: float(metrics[k]) for k in CARD_METRICS if k in metrics},
        "input": {"name": "contexts", "dtype": "float64", "shape": ["N", len(es.feature_names)],
                  "features": [{"name": f, "unit": FEATURE_UNITS.get(f, "")} for f in es.feature_names]},
        "output": {"name": "profiles", "dtype": "float64", "shape": ["N", int(es.L)], "unit": "m/s^2",
                   "meaning": f"longitudinal acceleration at {es.L} evenly spaced points of the action window "
                              "(time normalised to the overtake's duration)"},
        "check": {k: check[k] for k in ("n_events_checked", "max_abs_diff_mps2", "tolerance_mps2")},
        "runtime": "onnxruntime, CPUExecutionProvider, 1 intra-op thread (copacc.export.runtime.OnnxProfilePredictor)",
    }


def _card_markdown(card: dict[str, Any]) -> str:
    src, data = card["source"], card["data"]
    lines = [f"# {card['name']}", "", f"`{card['model_class']}` exported to ONNX by copacc {src['copacc_version']} "
             f"from run `{src['run_id']}` ({src['run_name']}; configuration `{src['config_label']}`, protocol "
             f"`{src['protocol']}`, commit `{src['git_commit'][:12]}`).", "",
             "## Data", "", f"EventSet fingerprint `{data['eventset_fingerprint']}`, {data['n_events']} events.", "",
             "## Metrics (the run's protocol estimates)", "", "| metric | value |", "|---|---|"]
    lines += [f"| `{k}` | {v:.4g} |" for k, v in card["metrics"].items()]
    lines += ["", "## Input", "", f"`{card['input']['name']}`: {card['input']['dtype']} "
              f"({', '.join(map(str, card['input']['shape']))}), columns in this order:", "",
              "| # | feature | unit |", "|---|---|---|"]
    lines += [f"| {i} | `{f['name']}` | {f['unit']} |" for i, f in enumerate(card["input"]["features"])]
    out, chk = card["output"], card["check"]
    lines += ["", "## Output", "", f"`{out['name']}`: {out['dtype']} ({', '.join(map(str, out['shape']))}) in "
              f"{out['unit']}: {out['meaning']}.", "", "## Check", "",
              f"Run against the Python model on all {chk['n_events_checked']} events of the EventSet: largest "
              f"absolute difference {chk['max_abs_diff_mps2']:.3g} m/s² (tolerance {chk['tolerance_mps2']:g}).", "",
              f"Runtime: {card['runtime']}.", ""]
    return "\n".join(lines)


def export_run(run_id: str, out_dir: str | Path = "models", name: str | None = None, fmt: str = "onnx",
               tolerance_mps2: float = 1e-4, log: bool = True) -> ExportOutcome:
    """Export the model of run ``run_id`` (module docstring); returns what was written and measured."""
    from copacc import tracking
    from copacc.data.eventset import EventSet
    from copacc.export.onnx_export import INPUT, NotExportable, to_onnx
    from copacc.export.runtime import OnnxProfilePredictor
    from copacc.zoo.base import PackedInputs

    if fmt != "onnx":
        raise ValueError(f"config key 'format': {fmt!r} is not supported (expected 'onnx')")
    if not run_id:
        raise ValueError("config key 'run_id': the training run to export is required (run_id=<MLflow run id>)")
    tracking.store_dir()
    try:
        run = tracking.find_run(str(run_id))
    except Exception as e:
        raise ValueError(f"run_id={run_id}: no such run in the store {tracking.store_label()} ({e})") from e
    tags = run.data.tags
    if "eventset" not in tags:
        raise ValueError(f"run {run_id}: no 'eventset' tag — not a copacc training run")
    es = EventSet.load(tags["eventset"])
    want = tags.get(tracking.TAG_FINGERPRINT)
    if want and es.fingerprint != want:
        raise ValueError(f"run {run_id}: its EventSet {tags['eventset']} now has fingerprint {es.fingerprint[:12]}, "
                         f"the run was trained on {want[:12]}")
    model = tracking.unwrap_predictor(tracking.load_predictor(f"runs:/{run_id}/model"))
    if isinstance(model, PackedInputs):
        raise NotExportable(f"run {run_id}: {type(model.model).__name__} reads the context windows; only models "
                            f"of the context features are exported")
    onnx_model = to_onnx(model)
    blob = onnx_model.SerializeToString()
    fast = OnnxProfilePredictor(blob)
    diff = float(np.abs(fast.predict(es.contexts) - np.asarray(model.predict(es.contexts), float)).max())
    name = name or default_name(tags.get("config_label", type(model).__name__), run.info.run_id)
    check = {"name": name, "n_events_checked": int(es.n), "max_abs_diff_mps2": diff,
             "tolerance_mps2": float(tolerance_mps2)}
    if not diff <= tolerance_mps2:
        raise RuntimeError(f"run {run_id}: the exported {type(model).__name__} differs from the Python model by up "
                           f"to {diff:.3g} m/s² on its EventSet (tolerance_mps2 = {tolerance_mps2:g}); not written")
    folder = Path(out_dir) / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "model.onnx").write_bytes(blob)
    card = model_card(run, es, model, check)
    (folder / "model_card.json").write_text(json.dumps(card, indent=2) + "\n")
    (folder / "model_card.md").write_text(_card_markdown(card))
    out = ExportOutcome(run.info.run_id, name, folder, type(model).__name__, int(es.n), diff, len(blob), card=card)
    if log:
        out.onnx_model_uri = tracking.log_onnx_model(onnx_model, run.info.run_id,
                                                     input_example={INPUT: es.contexts[:2]},
                                                     metadata={"copacc_card": json.dumps(card)})
        for f in ("model_card.md", "model_card.json"):
            tracking.log_file(folder / f, "export", run_id=run.info.run_id)
        tracking.log_metrics({"export/max_abs_diff_mps2": diff, "export/n_events_checked": float(es.n),
                              "export/onnx_kb": len(blob) / 1024}, run_id=run.info.run_id)
    _log.info("exported %s of run %s to %s: max |ONNX - Python| = %.3g m/s² on %d events, %.0f kB",
              out.model_class, run_id, folder, diff, es.n, len(blob) / 1024)
    return out


def outcome_dict(out: ExportOutcome) -> dict[str, Any]:
    """The outcome as plain data (for printing and JSON)."""
    d = asdict(out)
    d["folder"] = str(out.folder)
    return d
