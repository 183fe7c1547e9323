"""Hydra app: hyper-parameter search with Optuna over any key of the training config.

Usage::

    python -m copacc.cli.search hparams_search=cnn_decoder
    python -m copacc.cli.search hparams_search=random_forest model/decoder=none hparams_search.n_trials=50
    python -m copacc.cli.search hparams_search=cnn_decoder \\
        hparams_search.storage=postgresql://user@db/optuna          # several workers share the study

``hparams_search=<name>`` picks a search space, ``conf/hparams_search/<name>.yaml`` (see
``conf/hparams_search/cnn_decoder.yaml`` for every key); every other override is the base of every
trial. Each trial is a child MLflow run of the study's parent run; rerunning the same command
resumes the study; at the end the best trial becomes ``conf/experiment/best/<study>.yaml``, and the
command that reproduces it is printed. The search itself is :func:`copacc.search.run_search`
(:mod:`copacc.search`).

Exit codes: 0 done, 1 stopped after ``max_failures_in_a_row`` failed trials, 2 bad search space or
command, 130 interrupted (Ctrl-C, SIGTERM; rerun to resume).
"""

from __future__ import annotations

import logging
import sys

import hydra
from omegaconf import DictConfig

from copacc.paths import HYDRA_CONFIG_PATH
from copacc.search.runner import SearchStopped, run_search
from copacc.search.space import SearchConfigError

__all__ = ["main", "run_search"]

_log = logging.getLogger("copacc.search")


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="search")
def main(cfg: DictConfig) -> float:
    """Entry point (``python -m copacc.cli.search hparams_search=<name> [overrides]``)."""
    try:
        return run_search(cfg)
    except SearchConfigError as err:
        _log.error("%s", err)
        sys.exit(2)
    except SearchStopped as err:
        _log.error("%s", err)
        sys.exit(1)
    except KeyboardInterrupt:
        sys.exit(130)


if __name__ == "__main__":
    main()
