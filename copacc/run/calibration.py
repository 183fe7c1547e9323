"""The calibration sweep: the task of ``python -m copacc.cli.calibration`` (its page: :mod:`copacc.report.calibration`).

:func:`calibration_command` runs :data:`CONFIGS` — the paper pipeline (its mixture over the
classifier's clusters) and every end-to-end baseline, all of which return a predictive distribution —
under ``protocol=cv`` (5 folds × 3 repeats) on the default twin, as one Hydra multirun (joblib, 2
processes) into the MLflow experiment ``calibration``; finished runs of an identical earlier sweep are
reused.

Examples
--------
>>> CONFIGS[0], EXPERIMENT
('paper', 'calibration')
"""

from __future__ import annotations

from collections.abc import Sequence

from copacc.run.multirun import cv_multirun_command, run_multirun

__all__ = ["CONFIGS", "EXPERIMENT", "calibration_command", "run_calibration"]

#: every configuration of the default leaderboard whose model has a predictive distribution
CONFIGS: tuple[str, ...] = ("paper", "baseline/gpr", "baseline/gmr", "baseline/mlp", "baseline/ridge",
                            "baseline/knn", "baseline/mean")
EXPERIMENT = "calibration"


def calibration_command(configs: Sequence[str] = CONFIGS, seeds: str = "0", n_jobs: int = 2,
                        extra: Sequence[str] = ()) -> list[str]:
    """The Hydra multirun of the calibration board."""
    return cv_multirun_command(configs, seeds, n_jobs, EXPERIMENT, extra)


def run_calibration(configs: Sequence[str] = CONFIGS, seeds: str = "0", n_jobs: int = 2,
                    extra: Sequence[str] = ()) -> float:
    """Run the sweep; returns its wall time (s). Failed jobs are listed on the page, not raised."""
    return run_multirun(calibration_command(configs, seeds, n_jobs, extra))
