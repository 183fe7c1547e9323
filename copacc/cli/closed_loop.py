"""Hydra app: the closed loop on the twin — the shared-control trip re-run with a personalised ACC.

Usage::

    python -m copacc.cli.closed_loop                      # hybrid + MLP vs generic ACC and oracle
    python -m copacc.cli.closed_loop model=gpr closed_loop.baselines=[ridge] seed=2

A thin wrapper over :func:`copacc.run.closed_loop.run_closed_loop`: prints one row per controller
(override rate, time to pass, jerk, headway, time-to-collision, collisions, limit violations,
references clipped / refused). Returns the model's override rate.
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

_log = logging.getLogger("copacc.closed_loop")


def _report(out: object) -> None:
    from rich.console import Console
    from rich.table import Table
    m = out.metrics
    tab = Table(title="closed loop: the shared-control trip re-run per controller (means over overtakes, [95 % CI])")
    for c in ("controller", "override rate", "time to pass (s)", "max jerk (m/s³)", "min THW (s)", "min TTC (s)",
              "collisions", "limit violations", "refs clipped / refused"):
        tab.add_column(c, justify="right")
    for c in out.controllers:
        p = f"closed_loop/{c}/"
        tab.add_row(c, f"{m[p + 'override_rate']:.2f} [{m[p + 'override_rate_lo']:.2f}, {m[p + 'override_rate_hi']:.2f}]",
                    f"{m[p + 'pass_time_s']:.1f}", f"{m[p + 'max_jerk_mps3']:.2f}", f"{m[p + 'min_time_headway_s']:.2f}",
                    f"{m[p + 'min_ttc_s']:.1f}", f"{m[p + 'collisions']:.0f}", f"{m[p + 'limit_violations']:.0f}",
                    f"{m[p + 'references_clipped']:.0f} / {m[p + 'references_refused']:.0f}")
    con = Console()
    con.print(tab)
    con.print(f"MLflow run {out.run_id}; {out.seconds:.1f} s ("
              + ", ".join(f"{k} {v:.1f}" for k, v in out.timings.items()) + ")")


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="closed_loop")
def main(cfg: DictConfig) -> float:
    """Entry point (``copacc-closed-loop`` / ``python -m copacc.cli.closed_loop``)."""
    from copacc.run.closed_loop import run_closed_loop
    from copacc.run.models import model_label
    with exit_on_bad_input(_log):
        out = run_closed_loop(cfg, Path(HydraConfig.get().runtime.output_dir))
    _report(out)
    return float(out.metrics.get(f"closed_loop/{model_label(cfg)}/override_rate", float("nan")))


if __name__ == "__main__":
    main()
