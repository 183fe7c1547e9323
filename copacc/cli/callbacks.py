"""Hydra callback: one MLflow parent run per multirun sweep, every job a child run under it.

Configured in ``conf/config.yaml`` (``hydra.callbacks.mlflow_sweep``) and active only for the apps
named in ``apps`` (the training app). At the start of a sweep it creates the parent run in the
sweep's experiment and writes its id to ``<sweep dir>/mlflow_parent_run_id``; every job — in this
process (basic launcher) or in a worker process (joblib launcher) — reads that file and logs its
run as a child (:func:`parent_run_id`), in the parent's experiment — the sweep's
``experiment_name``, also when the swept experiment files name others — so that the MLflow UI
groups them. At the end the parent gets the tags ``n_jobs``,
``n_failed`` and ``failed_jobs`` (job numbers of children that ended FAILED) and ends FINISHED; a
crashed job is a FAILED child with its error, and the other jobs run on.

Examples
--------
>>> MlflowSweepCallback(apps=["train"]).apps
['train']
"""

from __future__ import annotations

import atexit
import logging
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig

__all__ = ["MlflowSweepCallback", "parent_run_id", "PARENT_FILE"]

_log = logging.getLogger(__name__)

PARENT_FILE = "mlflow_parent_run_id"


def parent_run_id(sweep_dir: str | Path) -> tuple[str, str] | None:
    """``(run id, experiment)`` of the parent run written for the sweep in ``sweep_dir``, or None."""
    f = Path(sweep_dir) / PARENT_FILE
    if not f.is_file():
        return None
    run_id, _, experiment = f.read_text().strip().partition("\n")
    return run_id, experiment


class MlflowSweepCallback(Callback):
    """Create the sweep's parent run, summarise its children at the end (see module docstring).

    Parameters
    ----------
    apps : list of str
        Hydra job names (``hydra.job.name``, the module's name, e.g. ``train``) this callback acts for.
    """

    def __init__(self, apps: list[str] | None = None) -> None:
        self.apps = list(apps) if apps is not None else ["train"]
        self._run_id: str | None = None
        self._experiment: str | None = None

    def _active(self, config: DictConfig) -> bool:
        return str(config.hydra.job.name) in self.apps

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if not self._active(config):
            return
        from copacc import tracking
        sweep_dir = Path(str(config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        self._experiment = str(config.experiment_name)
        overrides = " ".join(str(o) for o in config.hydra.overrides.task)
        self._run_id = tracking.create_run(self._experiment, run_name=f"sweep {sweep_dir.name}",
                                           tags={"sweep": "multirun", "sweep_dir": str(sweep_dir),
                                                 "sweep_overrides": overrides,
                                                 "launcher": str(config.hydra.launcher._target_).rsplit(".", 1)[-1]})
        (sweep_dir / PARENT_FILE).write_text(f"{self._run_id}\n{self._experiment}\n")
        # Hydra's sweeper raises at the end of a sweep with a failed job, before on_multirun_end:
        # the summary then runs at interpreter exit
        atexit.register(self._finish)
        _log.info("MLflow parent run %s for the sweep in %s", self._run_id, sweep_dir)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        self._finish()

    def _finish(self) -> None:
        """Tag the parent with the children's outcome and end it (once)."""
        if self._run_id is None:
            return
        run_id, self._run_id = self._run_id, None
        from copacc import tracking
        children = tracking.child_runs(self._experiment, run_id)
        failed = sorted(r.data.tags.get("job_num", "?") for r in children if r.info.status == "FAILED")
        tracking.end_run(run_id, "FINISHED", tags={"n_jobs": len(children), "n_failed": len(failed),
                                                           "failed_jobs": ",".join(failed)})
        if failed:
            _log.warning("sweep: %d of %d jobs failed (job numbers %s); see their MLflow runs", len(failed),
                         len(children), ", ".join(failed))
