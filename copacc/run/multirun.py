"""The Hydra multiruns the page commands run: one command line for a cv sweep of experiment files, and
running it as a user would type it.

``make results``, ``make calibration`` and ``make crossover`` each sweep experiment files under
``protocol=cv`` with the joblib launcher into their own MLflow experiment; :func:`cv_multirun_command`
is that command line and :func:`run_multirun` runs it (a failed job is reported on the page, not raised).

Examples
--------
>>> cmd = cv_multirun_command(["paper", "baseline/ridge"], "0,1", 2, "results")
>>> cmd[2:5], cmd[-1]
(['copacc.cli.train', '--multirun', 'experiment=paper,baseline/ridge'], 'hydra.launcher.n_jobs=2')
"""

from __future__ import annotations

import logging
import subprocess
import sys
import time
from collections.abc import Sequence

__all__ = ["cv_multirun_command", "run_multirun"]

_log = logging.getLogger("copacc.multirun")


def cv_multirun_command(configs: Sequence[str], seeds: str, n_jobs: int, experiment: str,
                        extra: Sequence[str] = (), first: Sequence[str] = ()) -> list[str]:
    """``python -m copacc.cli.train --multirun`` over the experiment files ``configs`` and the twin
    seeds ``seeds`` (Hydra's comma list), ``protocol=cv``, into MLflow experiment ``experiment``, on
    ``n_jobs`` joblib processes; ``first``: overrides swept before the experiment files (the outermost
    loop), ``extra``: any further overrides, last."""
    return [sys.executable, "-m", "copacc.cli.train", "--multirun", *first, f"experiment={','.join(configs)}",
            "protocol=cv", f"seed={seeds}", f"experiment_name={experiment}", "progress=false",
            "hydra/launcher=joblib", f"hydra.launcher.n_jobs={n_jobs}", *extra]


def run_multirun(cmd: Sequence[str]) -> float:
    """Run ``cmd`` (printed as a user would type it); its wall time in seconds. A non-zero exit is a
    warning: the failed jobs are listed on the page the command feeds."""
    _log.info("running: %s", " ".join(cmd[1:]).replace(sys.executable, "python"))
    t = time.perf_counter()
    r = subprocess.run(list(cmd), check=False)
    if r.returncode:
        _log.warning("the sweep exited with status %d (failed jobs are listed on the page)", r.returncode)
    return time.perf_counter() - t
