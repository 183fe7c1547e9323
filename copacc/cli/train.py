"""Hydra app: train and evaluate a ProfilePredictor under the paper's protocol, tracked in MLflow.

Usage::

    python -m copacc.cli.train experiment=paper            # make run
    python -m copacc.cli.train experiment=paper protocol.cluster_scope=all model/decoder=none

Builds (or reuses) the EventSet, runs :func:`copacc.evaluate.protocol.run_protocol`, logs params,
metrics, figures, tables and the fitted model to the project's MLflow store, checks that the logged
model reloads and predicts the same numbers, prints the results beside the paper's reported figures
and the command to open the MLflow UI. Returns the test MSE on the override events.
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

__all__ = ["main", "run", "PAPER"]

_log = logging.getLogger("copacc.train")

#: The paper's reported figures (on the authors' private data).
PAPER = {
    "test/all/accuracy": 0.8929, "test/all/f1_macro": 0.8565, "test/all/precision_macro": 0.8519,
    "test/all/recall_macro": 0.8667, "test/override/centroid_mse": 0.001308, "test/override/mse": 0.001088,
    "mse_ratio": 0.001088 / 0.001308, "test/override/mae": 0.0306, "test/override/dtw": 2.00,
    "test/override/pearson": 0.804, "train/all/k": 3,
}


def _truth_intents(ds: object, es: object) -> np.ndarray | None:
    if ds is None:
        return None
    import pandas as pd
    ev = ds.events.set_index(["trip", "event"])
    return ev.loc[pd.MultiIndex.from_arrays([es.trip, es.event]), "intent"].to_numpy()


def _figures(res: object, es: object, out: Path) -> list[Path]:
    from copacc import plots
    paths = [plots.plot_cluster_profiles(res.train.profiles, res.train_labels, res.model.centroids_,
                                         out / "cluster_profiles.png")]
    if res.silhouette:
        thr = getattr(res.model.k_selection, "threshold", None)
        paths.append(plots.plot_silhouette(res.silhouette, res.model.k_, out / "silhouette_vs_k.png", thr))
    if res.shap_importance is not None:
        paths.append(plots.plot_shap_importance(res.shap_importance, out / "shap_importance.png"))
    paths.append(plots.plot_confusion(res.confusion_cv, out / "confusion_cv.png", "confusion (5-fold CV, training part)"))
    paths.append(plots.plot_confusion(res.confusion_test, out / "confusion_test.png", "confusion (20 % test part)"))
    ovr = np.flatnonzero(res.test.mode == "override")[:4]
    if len(ovr):
        p = res.test_profiles
        titles = [f"{res.test.trip[i]} #{res.test.event[i]}" for i in ovr]
        paths.append(plots.plot_reconstruction(p["true"][ovr], p["centroid"][ovr], p["hybrid"][ovr],
                                               res.test.durations_s[ovr], titles, out / "reconstruction_overrides.png"))
    if {"accepted_acc", "override"} <= set(es.mode):
        paths.append(plots.plot_context_analysis(es.contexts_frame(), es.mode, out / "context_analysis.png"))
    return paths


def _report(metrics: dict[str, float], run_id: str, ui: str, timings: dict[str, float]) -> None:
    from rich.console import Console
    from rich.table import Table

    m = dict(metrics)
    if m.get("test/override/centroid_mse"):
        m["mse_ratio"] = m["test/override/mse"] / m["test/override/centroid_mse"]
    rows = [("K (number of clusters)", "train/all/k", "{:.0f}"),
            ("RF accuracy, test part", "test/all/accuracy", "{:.2%}"),
            ("RF macro F1, test part", "test/all/f1_macro", "{:.2%}"),
            ("RF macro precision, test", "test/all/precision_macro", "{:.2%}"),
            ("RF macro recall, test", "test/all/recall_macro", "{:.2%}"),
            ("RF accuracy, 5-fold CV", "cv/train/accuracy", "{:.2%}"),
            ("MSE overrides, centroid only", "test/override/centroid_mse", "{:.4g}"),
            ("MSE overrides, centroid + decoder", "test/override/mse", "{:.4g}"),
            ("MSE ratio decoder / centroid", "mse_ratio", "{:.3f}"),
            ("MAE overrides (m/s²)", "test/override/mae", "{:.4g}"),
            ("DTW overrides", "test/override/dtw", "{:.3g}"),
            ("Pearson r overrides", "test/override/pearson", "{:.3f}"),
            ("ARI clusters vs twin intents (train)", "train/all/ari_intent", "{:.3f}")]
    tab = Table(title="CoP-ACC on this data vs the paper (paper: reported on the authors' private data — "
                      "comparable in kind (ratios, unitless scores), not in absolute value)")
    tab.add_column("metric")
    tab.add_column("this run", justify="right")
    tab.add_column("paper", justify="right")
    for label, key, fmt in rows:
        v = m.get(key)
        p = PAPER.get(key)
        tab.add_row(label, "" if v is None else fmt.format(v), "" if p is None else fmt.format(p))
    con = Console()
    con.print(tab)
    con.print("time (s): " + ", ".join(f"{k} {v:.1f}" for k, v in timings.items()))
    con.print(f"MLflow run {run_id}; open the UI with:\n  {ui}")


def run(cfg: DictConfig, run_dir: Path, parent_run_id: str | None = None, run_name: str | None = None,
        extra_tags: dict[str, str] | None = None) -> float:
    """Build data, fit and evaluate, log everything; return ``test/override/mse``."""
    metrics = fit_and_log(cfg, run_dir, parent_run_id, run_name, extra_tags)
    return float(metrics.get("test/override/mse", np.nan))


def fit_and_log(cfg: DictConfig, run_dir: Path, parent_run_id: str | None = None, run_name: str | None = None,
                extra_tags: dict[str, str] | None = None) -> dict[str, float]:
    """Build data, fit and evaluate under the protocol, log everything to MLflow; return the metrics.

    ``parent_run_id`` makes the run a child (sweeps, searches); ``run_name`` and ``extra_tags``
    override the default name and add tags.
    """
    from copacc import tracking
    from copacc.cli.eventset import get_eventset
    from copacc.evaluate.protocol import run_protocol

    timings: dict[str, float] = {}
    t = time.perf_counter()
    es, ds, es_dir = get_eventset(cfg, quiet=True)
    timings["data"] = time.perf_counter() - t
    model = instantiate(cfg.model)
    pcfg = instantiate(cfg.protocol)
    family = type(model).__name__
    tracking.setup(cfg.experiment_name)
    tags = tracking.standard_tags(es.fingerprint, family)
    tags.update({"cluster_scope": pcfg.cluster_scope, "protocol": "paper", "eventset": str(es_dir)})
    tags.update(extra_tags or {})
    with tracking.start_run(cfg.experiment_name, run_name=run_name or f"{family}-seed{cfg.seed}", tags=tags,
                            parent_run_id=parent_run_id) as active:
        run_id = active.info.run_id
        tracking.log_params(OmegaConf.to_container(cfg, resolve=True))
        hydra_dir = run_dir / ".hydra"
        if hydra_dir.is_dir():
            tracking.log_dir(hydra_dir, ".hydra")
        t = time.perf_counter()
        res = run_protocol(es, model, pcfg, seed=int(cfg.seed), truth_intent=_truth_intents(ds, es))
        timings["protocol"] = time.perf_counter() - t
        timings.update({k.replace("_s", ""): v for k, v in res.timings.items()})
        t = time.perf_counter()
        tracking.log_metrics(res.metrics)
        fig_dir = run_dir / "figures"
        for p in _figures(res, es, fig_dir):
            tracking.log_figure(p)
        tracking.log_table(res.predictions, "predictions_test")
        if res.shap_importance is not None:
            tracking.log_table(res.shap_importance, "shap_importance")
        X_check = res.test.contexts
        uri = tracking.log_predictor(res.model, name="model", input_example=X_check[:2])
        reloaded = tracking.load_predictor(uri).predict(X_check)
        same = bool(np.array_equal(np.asarray(reloaded, float), res.model.predict(X_check)))
        tracking.log_metrics({"check/model_reload_identical": float(same)})
        if not same:
            raise RuntimeError("the logged model does not reproduce the in-memory predictions")
        timings["logging"] = time.perf_counter() - t
        tracking.log_metrics({f"time/{k}_s": v for k, v in timings.items()})
    _report(res.metrics, run_id, tracking.ui_command(), timings)
    return dict(res.metrics)


@hydra.main(version_base="1.3", config_path="../../conf", config_name="config")
def main(cfg: DictConfig) -> float:
    """Entry point (``copacc-train`` / ``python -m copacc.cli.train``)."""
    try:
        return run(cfg, Path(HydraConfig.get().runtime.output_dir))
    except ValueError as err:
        _log.error("%s", err)
        sys.exit(2)


if __name__ == "__main__":
    main()
