"""Hydra app: the counterfactual validation on the forced-ACC events, tracked in MLflow.

Usage::

    python -m copacc.cli.validate                        # the paper pipeline on the default twin
    python -m copacc.cli.validate model=gpr seed=1       # any model of the zoo, another twin seed
    python -m copacc.cli.validate eventset=/data/car/eventset   # your EventSet (no truth part)

A thin wrapper over :func:`copacc.run.validate.run_validation`: prints the potential-override rule,
the three groups' descriptors with each group's Wasserstein distance to the actual overrides and, on
the twin, the errors against the driver's desired profiles. Returns the model's MAE ratio to the ACC
against the truth (NaN without a twin).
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

_log = logging.getLogger("copacc.validate")


def _report(out: object, label: str) -> None:
    from rich.console import Console
    from rich.table import Table

    from copacc.data.profiles import DESCRIPTOR_NAMES
    m = out.metrics
    con = Console()
    con.print(f"potential-override rule: {out.rule}\nselects {m['validate/rule/n_selected']:.0f} of "
              f"{m['validate/rule/n_forced']:.0f} forced-ACC events"
              + (f" (against the truth: precision {m['validate/rule/truth_precision']:.2f}, recall "
                 f"{m['validate/rule/truth_recall']:.2f})" if "validate/rule/truth_precision" in m else ""))
    tab = Table(title="distributional validation: mean per group; W1 = Wasserstein distance to the actual overrides [95 % CI]")
    tab.add_column("group")
    for q in DESCRIPTOR_NAMES:
        tab.add_column(q, justify="right")
    for g in ("baseline", "override", "predicted"):
        cells = []
        for q in DESCRIPTOR_NAMES:
            c = f"{m[f'validate/{g}/{q}']:.3g}"
            if f"validate/{g}/wasserstein_{q}" in m:
                c += (f"  W1 {m[f'validate/{g}/wasserstein_{q}']:.3g} [{m[f'validate/{g}/wasserstein_{q}_lo']:.3g}, "
                      f"{m[f'validate/{g}/wasserstein_{q}_hi']:.3g}]")
            cells.append(c)
        tab.add_row(f"{g} (n={m[f'validate/{g}/n_events']:.0f})", *cells)
    con.print(tab)
    names = sorted({k.split("/")[2] for k in m if k.startswith("validate/truth/")} - {"onset"})
    if names:
        tt = Table(title="against the driver's desired profile (twin truth), potential-override events")
        for c in ("controller / model", "MAE (m/s²)", "DTW", "peak err (m/s²)", "velocity-gained err (m/s)", "MAE / ACC MAE [95 % CI]"):
            tt.add_column(c, justify="right")
        for n in ["acc"] + [x for x in names if x != "acc"]:
            p = f"validate/truth/{n}/"
            ratio = "" if n == "acc" else f"{m[p + 'mae_ratio_to_acc']:.2f} [{m[p + 'mae_ratio_to_acc_lo']:.2f}, {m[p + 'mae_ratio_to_acc_hi']:.2f}]"
            tt.add_row(n + (" (model)" if n == label else ""), f"{m[p + 'mae']:.3f}", f"{m[p + 'dtw']:.2f}",
                       f"{m[p + 'peak_accel_err']:.3f}", f"{m[p + 'velocity_gained_err']:.3f}", ratio)
        con.print(tt)
    con.print(f"MLflow run {out.run_id}; {out.seconds:.1f} s")


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="validate")
def main(cfg: DictConfig) -> float:
    """Entry point (``copacc-validate`` / ``python -m copacc.cli.validate``)."""
    from copacc.run.models import model_label
    from copacc.run.validate import run_validation
    with exit_on_bad_input(_log):
        out = run_validation(cfg, Path(HydraConfig.get().runtime.output_dir))
    label = model_label(cfg)
    _report(out, label)
    return float(out.metrics.get(f"validate/truth/{label}/mae_ratio_to_acc", float("nan")))


if __name__ == "__main__":
    main()
