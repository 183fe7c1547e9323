"""The champion of a leaderboard: its best configuration's model, registered, under the alias ``champion``.

:func:`promote_champion` takes a built board (:func:`copacc.run.leaderboard.make_board`) and its
selection, picks the configuration ranked first on the board's first metric (or ``metric``), and
among that configuration's runs the one on the first data set (strata sorted; with one run per
configuration, that run). Its logged model becomes a new version of the registered model
``copacc-<experiment>`` (:func:`copacc.tracking.registered_name`), tagged with the configuration,
the metric and its estimate, the data fingerprint and the source run, and the alias ``champion``
moves to it — so that ``models:/copacc-<experiment>@champion`` always loads the best model of the
latest leaderboard, whatever its family, and the previous champions stay as older versions.

Examples
--------
>>> import pandas as pd
>>> best_label(pd.DataFrame({"label": ["a", "b"], "test/all/mse rank": [2.0, 1.0]}), "test/all/mse")
'b'
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import pandas as pd

__all__ = ["Champion", "best_label", "promote_champion"]

_log = logging.getLogger("copacc.leaderboard")


@dataclass
class Champion:
    """The registered champion: ``models:/<name>@champion`` is ``version`` of ``name``, from ``run_id``."""

    name: str
    version: str
    run_id: str
    label: str
    metric: str
    value: float                 #: the leaderboard's value of the configuration (over its runs)
    run_value: float = float("nan")   #: the registered run's own value of the metric
    n_runs: int = 1              #: the configuration's runs the leaderboard's value is over

    @property
    def line(self) -> str:
        """One line that says which number is which: the configuration's, and the registered run's own."""
        over = f"mean of its {self.n_runs} runs" if self.n_runs > 1 else "its one run"
        own = f"; that run's own {self.metric} = {self.run_value:.4g}" if self.n_runs > 1 else ""
        return (f"champion: {self.label} — {self.metric} = {self.value:.4g} on the leaderboard ({over}); registered "
                f"run {self.run_id}{own} as {self.name} version {self.version}; load it as {self.uri}")

    @property
    def uri(self) -> str:
        from copacc.tracking import CHAMPION
        return f"models:/{self.name}@{CHAMPION}"


def best_label(table: pd.DataFrame, metric: str) -> str:
    """The configuration ranked first on ``metric`` (rank 1 is best; the board's ``<metric> rank`` column)."""
    col = f"{metric} rank"
    if col not in table:
        raise ValueError(f"the board has no ranks for {metric!r} (its metrics: "
                         f"{[c[:-5] for c in table.columns if c.endswith(' rank')]})")
    return str(table.sort_values([col, "label"])["label"].iloc[0])


def promote_champion(board: Any, sel: Any, experiment: str, metric: str | None = None) -> Champion:
    """Register the best configuration's model and point the ``champion`` alias at it (module docstring)."""
    from copacc import tracking
    metric = metric or board.metrics[0]
    label = best_label(board.table, metric)
    runs = sel.finished[sel.finished["label"] == label].sort_values(["stratum", "run_id"])
    run = runs.iloc[0]
    value = float(board.table.set_index("label").loc[label, metric])
    run_value = float(run.get(f"metrics.{metric}", float("nan")))
    n_runs = int(runs["run_id"].nunique())
    name = tracking.registered_name(experiment)
    tags = {"config_label": label, "leaderboard_metric": metric, "leaderboard_value": f"{value:.6g}",
            "dataset_fingerprint": str(run.get("tags.dataset_fingerprint", run["stratum"])),
            "source_run_id": run["run_id"], "n_configurations": len(board.table)}
    own = f"; this run's own {metric} = {run_value:.4g}" if n_runs > 1 else ""
    version = tracking.register_model(f"runs:/{run['run_id']}/model", name, tags={**tags, "run_value": f"{run_value:.6g}"},
                                      description=f"champion of the leaderboard of {experiment!r}: {label}, "
                                                  f"{metric} = {value:.4g} over its {n_runs} run(s){own}")
    tracking.set_alias(name, tracking.CHAMPION, version)
    champ = Champion(name, version, str(run["run_id"]), label, metric, value, run_value, n_runs)
    _log.debug("%s", champ.line)           # the command prints it once
    return champ
