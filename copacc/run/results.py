"""The default leaderboard's sweep: the task of ``make results`` (its page: :mod:`copacc.report.results`).

:func:`run_default_sweep` runs :data:`DEFAULT_CONFIGS` — the paper pipeline, its ablations and the
end-to-end baselines — under ``protocol=cv`` (5 folds × 3 repeats) on the default twin, as one Hydra
multirun (joblib launcher, 2 processes) into the MLflow experiment ``results``: the same command a
user can type (printed). Finished runs of an identical earlier sweep are reused.
:func:`copacc.report.results.write_results` then reads only the store.

Examples
--------
>>> len(DEFAULT_CONFIGS) >= 12 and DEFAULT_CONFIGS[0]
'paper'
"""

from __future__ import annotations

from collections.abc import Sequence

from copacc.run.multirun import cv_multirun_command, run_multirun

__all__ = ["DEFAULT_CONFIGS", "EXPERIMENT", "sweep_command", "run_default_sweep"]

#: the default leaderboard: experiment files (conf/experiment/), the reference first
DEFAULT_CONFIGS: tuple[str, ...] = (
    "paper", "ablation/no_decoder", "ablation/oracle_labels", "ablation/no_augmentation",
    "ablation/predicted_train_labels", "ablation/fixed_k3", "ablation/bic",
    "baseline/mean", "baseline/ridge", "baseline/knn", "baseline/gpr", "baseline/gmr", "baseline/mlp",
)
EXPERIMENT = "results"


def sweep_command(configs: Sequence[str] = DEFAULT_CONFIGS, seeds: str = "0", n_jobs: int = 2,
                  extra: Sequence[str] = ()) -> list[str]:
    """The Hydra multirun of the default leaderboard."""
    return cv_multirun_command(configs, seeds, n_jobs, EXPERIMENT, extra)


def run_default_sweep(configs: Sequence[str] = DEFAULT_CONFIGS, seeds: str = "0", n_jobs: int = 2,
                      extra: Sequence[str] = ()) -> float:
    """Run the default leaderboard sweep; returns its wall time in seconds (a failed job is reported on
    the results page, not raised)."""
    return run_multirun(sweep_command(configs, seeds, n_jobs, extra))
