"""Hydra app: build the EventSet (from the twin data set by default, or from your logs) and summarise it.

Usage::

    python -m copacc.cli.eventset                           # the default twin data set (make run)
    python -m copacc.cli.eventset logs=/data/car/logs annotations=/data/car/annotations.csv \\
        trips=/data/car/trips.csv channels=my_car eventset_out=/data/car/eventset

Prints how many events were kept and every skipped one with its reason, the counts per mode and the
feature distributions by mode, and writes ``context_analysis.png`` into the Hydra run folder.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from copacc.data.twin.config import TwinConfigError
from copacc.paths import HYDRA_CONFIG_PATH

__all__ = ["main", "run"]

_log = logging.getLogger("copacc.eventset")


def run(cfg: DictConfig, run_dir: Path) -> int:
    """Build (or reuse) the EventSet, print its summary and write the context figure."""
    from rich.console import Console

    from copacc.data.twin.summary import render_summary
    from copacc.plots import plot_context_analysis

    if cfg.logs is None:                        # the twin: show its summary first
        from copacc.cli.twin import run as run_twin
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


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="config")
def main(cfg: DictConfig) -> int:
    """Entry point (``copacc-eventset`` / ``python -m copacc.cli.eventset``)."""
    from copacc.run.checks import check_root_config
    try:
        check_root_config(cfg)
        return run(cfg, Path(HydraConfig.get().runtime.output_dir))
    except TwinConfigError as err:
        _log.error("invalid twin configuration: %s", err)
        sys.exit(2)
    except (FileNotFoundError, ValueError) as err:
        _log.error("%s", err)
        sys.exit(2)


if __name__ == "__main__":
    main()
