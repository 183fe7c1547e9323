"""Hydra app: simulate the twin data set (or reuse the cached copy) and print its summary.

Usage::

    python -m copacc.cli.twin                                    # the default data set
    python -m copacc.cli.twin seed=3 twin.driver.desired_speed_offset_kmh=15
    python -m copacc.cli.twin --multirun seed=0,1,2
    python -m copacc.cli.twin report=true                        # + the realism report (conf/realism/)

Writes the summary tables (CSV) and ``example_events.png`` into the Hydra run folder and returns
the number of events. With ``report=true`` it also measures the logs as real ACC and human driving
data are measured (:mod:`copacc.data.twin.realism`) and prints the numbers beside the references
of ``conf/realism/default.yaml`` (``realism.csv`` in the run folder). A thin wrapper over
:func:`copacc.run.twin.run_twin`.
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

__all__ = ["main"]

_log = logging.getLogger("copacc.twin")


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="twin")
def main(cfg: DictConfig) -> int:
    """Entry point (``copacc-twin`` / ``python -m copacc.cli.twin``)."""
    from copacc.app_configs import ConfigError, check_config
    from copacc.run.twin import run_twin
    try:
        check_config(cfg)
        return run_twin(cfg, Path(HydraConfig.get().runtime.output_dir))
    except TwinConfigError as err:
        _log.error("invalid twin configuration: %s", err)
        sys.exit(2)
    except ConfigError as err:
        _log.error("%s", err)
        sys.exit(2)


if __name__ == "__main__":
    main()
