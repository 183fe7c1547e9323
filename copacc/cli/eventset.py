"""Hydra app: build the EventSet (from the twin data set by default, or from your logs) and summarise it.

Usage::

    python -m copacc.cli.eventset                           # the default twin data set (make run)
    python -m copacc.cli.eventset logs=/data/car/logs annotations=/data/car/annotations.csv \\
        trips=/data/car/trips.csv channels=my_car eventset_out=/data/car/eventset

Prints how many events were kept and every skipped one with its reason, the counts per mode and the
feature distributions by mode, and writes ``context_analysis.png`` into the Hydra run folder. A thin
wrapper over :func:`copacc.run.eventset.run_eventset`.
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from copacc.cli._errors import exit_on_bad_input
from copacc.paths import HYDRA_CONFIG_PATH

__all__ = ["main"]

_log = logging.getLogger("copacc.eventset")


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="eventset")
def main(cfg: DictConfig) -> int:
    """Entry point (``copacc-eventset`` / ``python -m copacc.cli.eventset``)."""
    from copacc.app_configs import check_config
    from copacc.run.eventset import run_eventset
    with exit_on_bad_input(_log):
        check_config(cfg)
        return run_eventset(cfg, Path(HydraConfig.get().runtime.output_dir))


if __name__ == "__main__":
    main()
