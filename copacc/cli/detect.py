"""Hydra app: detect overtakes in a folder of logs, write annotations, evaluate against the twin's truth.

Usage::

    python -m copacc.cli.detect                       # the default twin data set, detector=lane
    python -m copacc.cli.detect detector=kinematic    # without the lane channel
    python -m copacc.cli.detect downstream=true       # + the paper pipeline on detected annotations
    python -m copacc.cli.detect logs=/data/car/logs channels=my_car detect_out=/data/car/detected
    python -m copacc.cli.detect logs=/data/car/logs channels=my_car build.table_layout=long build.time_column=time
    python -m copacc.cli.detect logs=/data/comma/logs channels=toyota_rav4_comma2k19 detector=kinematic \
        'build.dbc_paths=[/dbc/toyota_rav4_2017_pt_generated.dbc,/dbc/toyota_adas.dbc]'

Logs are read exactly as the EventSet build reads them (the ``build`` group: ``table_layout``,
``time_column``, ``dbc_paths``, ``rate_hz``, ``max_gap_s``, ...). One log per trip,
``<trip>.parquet | .mf4 | .csv | .log``; other files, and those matching ``detect_ignore`` (file-name
patterns, default ``[annotations.csv, trips.csv, lane_changes.csv, detect_skipped.csv, "*.tmp", ".*"]``),
are ignored with a logged note. Writes, in ``detect_out``:

* ``annotations.csv`` — trip, event, t0, t_end, direction, confidence, lane_change_s, t_end_rule
  (``return`` / ``pass``: the ego returned, or stayed in the passing lane and the event ends at the
  pass); the EventSet build takes it like a hand-made one;
* ``lane_changes.csv`` — every lane change found: trip, change, t_start, t_end, duration_s, direction,
  shift_m, used_in_event, role (out / return), rejected (why it was left out, if it was);
* ``detect_skipped.csv`` — trip, file, reason for every trip that could not be used (unreadable log,
  missing channel, detector error); the other trips go on, and the app fails (exit 2) only when
  every trip does;

and one figure per trip for the first ``n_figures`` trips; on twin data, scores the detections against
the ground-truth passing phases (precision, recall, F1, t0/t_end errors) and logs them to MLflow
(experiment ``detection``). A thin wrapper over :func:`copacc.run.detect.run_detection`.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from copacc.paths import HYDRA_CONFIG_PATH

__all__ = ["main"]

_log = logging.getLogger("copacc.detect")


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="detect")
def main(cfg: DictConfig) -> None:
    """Entry point (``copacc-detect`` / ``python -m copacc.cli.detect``)."""
    from copacc.app_configs import check_config
    from copacc.run.detect import run_detection
    try:
        check_config(cfg)
        run_detection(cfg, Path(HydraConfig.get().runtime.output_dir))
    except ValueError as err:
        _log.error("%s", err)
        sys.exit(2)


if __name__ == "__main__":
    main()
