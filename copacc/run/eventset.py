"""The EventSet task: build (or reuse) the EventSet of the configured data and summarise it.

:func:`run_eventset` is the task of ``python -m copacc.cli.eventset``: how many events were kept and
every skipped one with its reason, the counts per mode and the feature distributions by mode (CSV in
the run folder), and ``context_analysis.png``. On the twin it shows the data set's summary first.
"""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

__all__ = ["run_eventset"]

_log = logging.getLogger("copacc.eventset")


def run_eventset(cfg: DictConfig, run_dir: Path) -> int:
    """Build (or reuse) the EventSet, print its summary and write the context figure."""
    from rich.console import Console

    from copacc.data.twin.summary import render_summary
    from copacc.plots import plot_context_analysis

    if cfg.logs is None:                        # the twin: show its summary first
        from copacc.run.twin import run_twin
        run_twin(cfg, run_dir)
    from copacc.run.data import get_eventset

    es, _, out = get_eventset(cfg)
    _log.info("EventSet %s (fingerprint %s)", out, es.fingerprint[:12])
    skipped = es.meta.get("skipped", [])
    _log.info("EventSet: %d event(s) kept, %d skipped", es.n, len(skipped))
    for s in skipped:
        _log.warning("skipped trip %s event %s: %s", s["trip"], s["event"], s["reason"])
    tables = es.summary()
    render_summary({k: tables[k] for k in ("counts_by_mode", "features_by_mode")},
                   title=f"EventSet: {es.n} events, L = {es.L}  ({out})")
    Console().print(f"EventSet fingerprint: {es.fingerprint}")
    run_dir.mkdir(parents=True, exist_ok=True)
    for name, df in tables.items():
        df.to_csv(run_dir / f"eventset_{name}.csv")
    if {"accepted_acc", "override"} & set(es.mode):
        fig = plot_context_analysis(es.contexts_frame(), es.mode, run_dir / "context_analysis.png")
        _log.info("context analysis figure: %s", fig)
    return es.n
