"""Hydra app: predict every event of a new drive with a logged model, and score it where it can be scored.

Usage::

    python -m copacc.cli.predict model=runs:/<run id>/model eventset=/data/car/eventset
    python -m copacc.cli.predict model=models:/copacc-paper@champion logs=/data/car/logs channels=my_car
    python -m copacc.cli.predict model=runs:/<run id>/model seed=1        # another twin seed (data=twin)
    python -m copacc.cli.predict model=/path/to/model predict.model_sha256=<digest> eventset=…

``model=…`` is ``predict.model`` (this app fits nothing, so the zoo's ``model`` group has no use here
and the argument is renamed before Hydra reads it); the data come as in every other app (``eventset=``,
``logs=`` + ``channels=`` + ``annotations=``, or the twin). A thin wrapper over
:func:`copacc.run.predict.run_prediction`: writes ``predictions.parquet``, ``metrics.json`` and
``predicted_vs_actual.png`` into ``predict.out`` (default the Hydra run folder), prints the metrics on
the manual and override events, and exits with status 2 and the message on bad input (a model that
cannot be loaded, an EventSet it cannot read). Returns the MSE over the scored events (NaN: none).

Examples
--------
>>> _as_predict_model(["model=runs:/abc/model", "seed=1", "model.alpha=2"])
['predict.model=runs:/abc/model', 'seed=1', 'model.alpha=2']
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from copacc.cli._errors import exit_on_bad_input
from copacc.paths import HYDRA_CONFIG_PATH

__all__ = ["main"]

_log = logging.getLogger("copacc.predict")


def _as_predict_model(args: list[str]) -> list[str]:
    """``model=<uri>`` -> ``predict.model=<uri>`` (the issue's spelling; nothing else is renamed)."""
    return [f"predict.{a}" if a.startswith("model=") else a for a in args]


def _report(out: object) -> None:
    from rich.console import Console
    from rich.table import Table

    from copacc.evaluate.metrics import PROFILE_METRICS
    s, con = out.summary, Console()
    con.print(f"model {s['model']} ({s['predictor_class'] or 'class not recorded'}) on {s['eventset']}: "
              f"{s['n_predicted']} events predicted, {s['n_events']} scored ({'/'.join(s['scored_modes'])})")
    if s["n_events"]:
        # one row per metric, one column per subset: as narrow as the subsets are few (fits 100 columns)
        tab = Table(title="predicted vs executed profiles, mean over the scored events")
        subsets = {k: v for k, v in s["subsets"].items() if v["n_events"]}
        tab.add_column("metric", no_wrap=True)
        for subset, v in subsets.items():
            tab.add_column(f"{subset} (n={v['n_events']})", justify="right", no_wrap=True)
        for m in PROFILE_METRICS:
            tab.add_row(m, *("" if v.get(m) is None else f"{v[m]:.4g}" for v in subsets.values()))
        con.print(tab)
    else:
        con.print(s["note"])
    if s.get("in_sample"):
        con.print("[yellow]this EventSet is the model's training data: in-sample numbers[/yellow]")
    if s.get("n_outside_training_range"):
        con.print(f"{s['n_outside_training_range']} of {s['n_predicted']} events lie outside the training contexts' "
                  "range (column outside_training_range)")
    files = [f for f in ("predictions.parquet", "metrics.json", "predicted_vs_actual.png") if (out.out / f).is_file()]
    con.print(f"wrote {', '.join(files)} to {out.out}" + (f"; MLflow run {out.run_id}" if out.run_id else ""))


@hydra.main(version_base="1.3", config_path=HYDRA_CONFIG_PATH, config_name="predict")
def _app(cfg: DictConfig) -> float:
    from copacc.run.predict import run_prediction
    with exit_on_bad_input(_log):
        out = run_prediction(cfg, Path(HydraConfig.get().runtime.output_dir))
    _report(out)
    return float(out.metrics.get("predict/all/mse", float("nan")))


def main() -> float:
    """Entry point (``copacc-predict`` / ``python -m copacc.cli.predict``)."""
    sys.argv[1:] = _as_predict_model(sys.argv[1:])
    return _app()


if __name__ == "__main__":
    main()
