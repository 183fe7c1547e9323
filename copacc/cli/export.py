"""Hydra app: export a tracked run's model to one checked ONNX graph and a model card.

Usage::

    python -m copacc.cli.export run_id=<run id>                 # -> models/<label>-<id>/
    python -m copacc.cli.export run_id=<run id> name=hybrid-v1 out_dir=/srv/models log=false

A thin wrapper over :func:`copacc.run.export.export_run` (config ``conf/export.yaml``): prints
where the graph and its card went and the largest difference to the Python model over the run's
EventSet. A model that cannot be exported, an unknown run or a bad key end with its reason and
exit status 2. Returns that largest difference (m/s²).
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from copacc.cli._errors import exit_on_bad_input
from copacc.paths import HYDRA_CONFIG_PATH

__all__ = ["main"]

_log = logging.getLogger("copacc.export")


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="export")
def main(cfg: DictConfig) -> float:
    """Export ``cfg.run_id``'s model (module docstring)."""
    from copacc.run.export import export_run
    with exit_on_bad_input(_log):
        out = export_run(cfg.run_id, out_dir=cfg.out_dir, name=cfg.name, fmt=cfg.format,
                         tolerance_mps2=float(cfg.tolerance_mps2), log=bool(cfg.log))
    print(f"exported {out.model_class} of run {out.run_id} -> {out.folder}/model.onnx ({out.onnx_bytes / 1024:.0f} kB)\n"
          f"checked on all {out.n_events_checked} events of its EventSet: max |ONNX - Python| = "
          f"{out.max_abs_diff_mps2:.3g} m/s²\nmodel card: {out.folder}/model_card.md"
          + (f"\nself-contained MLflow model: {out.onnx_model_uri}" if out.onnx_model_uri else ""))
    return out.max_abs_diff_mps2


if __name__ == "__main__":
    main()
