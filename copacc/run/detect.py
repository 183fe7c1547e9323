"""The detection task: find the overtakes in a folder of logs, write annotations, score them against the twin.

:func:`detect_folder` runs a detector over every log of a folder (one trip in memory at a time);
:func:`run_detection` is the whole task of ``python -m copacc.cli.detect``: the logs (the twin's by
default), ``annotations.csv`` (trip, event, t0, t_end, direction, confidence — the EventSet build
takes it like a hand-made one), one figure per trip for the first ``n_figures`` trips, on twin data the
scores against the ground-truth passing phases (precision, recall, F1, t0/t_end errors), optionally the
paper pipeline on detected vs annotated events (``downstream=true``), all logged to MLflow (experiment
``detection``).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

__all__ = ["detect_folder", "run_detection"]

_log = logging.getLogger("copacc.detect")


def detect_folder(log_dir: Path, detector: object, channel_map: object = None, rate_hz: float = 50.0,
                  progress: bool = True, trips: list[str] | None = None, keep_frames: int = 0
                  ) -> tuple[pd.DataFrame, dict]:
    """Run ``detector`` on every log of ``log_dir`` (or the listed trips), one trip in memory at a time.

    Returns the annotations and the synchronised frames of the first ``keep_frames`` trips (for figures).
    """
    from tqdm.auto import tqdm

    from copacc.data.build import BuildConfig, read_log
    from copacc.data.ingest.sync import synchronise

    order = {".parquet": 0, ".mf4": 1, ".csv": 2, ".log": 3}     # one log per trip; Parquet preferred
    paths = sorted((p for p in log_dir.iterdir() if p.suffix.lower() in order),
                   key=lambda p: (p.stem, order[p.suffix.lower()]))
    by_trip: dict[str, Path] = {}
    for p in paths:
        by_trip.setdefault(p.stem, p)
    if trips is not None:
        by_trip = {k: v for k, v in by_trip.items() if k in trips}
    out, frames = [], {}
    for trip, p in tqdm(sorted(by_trip.items()), desc="detect: trips", unit="trip", disable=not progress):
        raw = read_log(p, channel_map, BuildConfig())
        sf = synchronise(raw, rate_hz)
        out.append(detector.detect(sf.t, sf.data, trip=trip, source=str(p)))
        if len(frames) < keep_frames:
            frames[trip] = sf
    ann = pd.concat(out, ignore_index=True) if out else pd.DataFrame(columns=["trip", "event", "t0", "t_end"])
    return ann, frames


def _figure(sf: object, det: pd.DataFrame, truth: pd.DataFrame | None, path: Path) -> Path:
    from copacc.plots import plot_detections
    return plot_detections(sf.t, sf.data, det, truth, path)


def run_detection(cfg: DictConfig, run_dir: Path) -> dict[str, float]:
    """Detect, write, plot, evaluate (twin), optionally the downstream comparison."""
    from copacc import tracking
    from copacc.data.ingest.channel_map import load_channel_map
    from copacc.data.twin.dataset import cached_dataset
    from copacc.detect.evaluate import match_events
    from copacc.run.data import build_twin_config

    detector = instantiate(cfg.detector)
    ds = None
    if cfg.logs is None:
        ds, _ = cached_dataset(build_twin_config(cfg), int(cfg.seed), Path(cfg.cache_dir), n_jobs=int(cfg.n_jobs),
                               progress=bool(cfg.progress))
        logs, cmap = ds.root / "logs", None
        out = Path(cfg.detect_out) if cfg.detect_out else ds.root / f"detected-{type(detector).__name__}"
    else:
        logs = Path(cfg.logs)
        cmap = load_channel_map(cfg.channels) if cfg.channels else None
        out = Path(cfg.detect_out) if cfg.detect_out else logs.parent / "detected"
    t = time.perf_counter()
    det, frames = detect_folder(logs, detector, cmap, progress=bool(cfg.progress), keep_frames=int(cfg.n_figures))
    wall = time.perf_counter() - t
    out.mkdir(parents=True, exist_ok=True)
    det.to_csv(out / "annotations.csv", index=False)
    _log.info("detected %d overtake(s) in %d trip(s) in %.1f s -> %s", len(det), det["trip"].nunique(), wall,
              out / "annotations.csv")
    truth = None
    if ds is not None:
        truth = ds.events.rename(columns={"t0_s": "t0", "t_end_s": "t_end"})[["trip", "event", "t0", "t_end"]]
    for trip in sorted(frames)[: int(cfg.n_figures)]:
        _figure(frames[trip], det[det["trip"] == trip], None if truth is None else truth[truth["trip"] == trip],
                run_dir / f"detections_{trip}.png")
    metrics: dict[str, float] = {"detect/all/wall_s": wall, "detect/all/n_detected": float(len(det))}
    if truth is not None:
        s = match_events(det, truth)
        metrics.update({f"detect/all/{k}": float(v) for k, v in s.items() if k != "matches"})
        _log.info("vs ground truth: precision %.3f, recall %.3f, F1 %.3f, |t0 err| %.2f s, |t_end err| %.2f s",
                  s["precision"], s["recall"], s["f1"], s["t0_mae_s"], s["t_end_mae_s"])
    if cfg.downstream and ds is not None:
        metrics.update(_downstream(cfg, ds, out / "annotations.csv"))
    tracking.setup("detection")
    tags = {"detector": type(detector).__name__, "data": str(logs)}
    with tracking.start_run("detection", run_name=f"{type(detector).__name__}-seed{cfg.seed}", tags=tags):
        tracking.log_params(OmegaConf.to_container(cfg, resolve=True))
        tracking.log_metrics(metrics)
        for p in sorted(run_dir.glob("detections_*.png")):
            tracking.log_figure(p)
        tracking.log_table(det, "detected_annotations")
    from rich.console import Console
    Console().print({k: round(v, 4) for k, v in metrics.items()})
    return metrics


def _downstream(cfg: DictConfig, ds: object, detected_csv: Path) -> dict[str, float]:
    """The paper protocol on EventSets built from ground-truth vs detector-made annotations."""
    from copacc.data.build import build_eventset
    from copacc.evaluate.protocol import run_protocol

    out: dict[str, float] = {}
    bcfg = instantiate(cfg.build)
    for name, ann in (("annotated", ds.root / "annotations.csv"), ("detected", detected_csv)):
        es, rep = build_eventset(ds.root / "logs", ann, trips=ds.root / "trips.csv", cfg=bcfg, progress=False)
        res = run_protocol(es, instantiate(cfg.model), instantiate(cfg.protocol), seed=int(cfg.seed))
        for k in ("hybrid/test/all/accuracy", "hybrid/test/all/f1_macro", "test/override/mse", "hybrid/test/override/centroid_mse",
                  "test/override/corr", "hybrid/train/k"):
            out[f"downstream/{name}/{k}"] = float(res.metrics.get(k, np.nan))
        out[f"downstream/{name}/n_events"] = float(es.n)
    return out
