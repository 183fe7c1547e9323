"""What a fleet job records in MLflow: the parent run, a child per driver, tables and the curve.

:func:`log_fleet` is called by :func:`copacc.run.fleet.run_fleet` once every task is done; see that
module for what each name means. Metric names are those of a training run (``test/<subset>/<metric>``,
the personal model on all the driver's training events) with the variant as a prefix for the other
two (``population/test/...``, ``prior/test/...``); the curve is ``curve/<variant>/<metric>`` with the
median training count as the step (the MLflow UI plots it against the step).

Examples
--------
>>> variant_key("population", "test/override/mse")
'population/test/override/mse'
>>> variant_key("personal", "test/override/mse")
'test/override/mse'
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

__all__ = ["log_fleet", "variant_key", "fleet_metrics"]

_log = logging.getLogger("copacc.fleet")


def _command() -> str:
    """The command line of this fleet job (Hydra's overrides), for the page's "reproduce" line."""
    try:
        from hydra.core.hydra_config import HydraConfig
        over = list(HydraConfig.get().overrides.task)
    except ValueError:                                   # not inside a Hydra app (a test, a notebook)
        return ""
    return " ".join(["python -m copacc.cli.fleet", *over])


def variant_key(variant: str, key: str) -> str:
    """The metric name of ``key`` for ``variant``: the personal model keeps the training run's name."""
    return key if variant == "personal" else f"{variant}/{key}"


def _metric_cols(rows: pd.DataFrame) -> list[str]:
    return [c for c in rows.columns if c.startswith("test/")]


def fleet_metrics(rows: pd.DataFrame, curve: pd.DataFrame, metric: str, be: dict[str, str | None]) -> dict[str, float]:
    """The parent run's scalar metrics: each variant's mean over drivers at size ``all`` (population:
    its only size), the break-even sizes (NaN-free: absent when never reached) and the counts."""
    out: dict[str, float] = {}
    cols = [c for c in _metric_cols(rows) if not c.endswith("/n_events")]
    for v in ("personal", "population", "prior"):
        g = rows[(rows["variant"] == v) & (rows["size"] == ("-" if v == "population" else "all"))]
        for c in cols:
            x = g[c].dropna()
            if len(x):
                out[variant_key(v, c)] = float(x.mean())
    for v, s in be.items():
        if s is not None:
            n = curve[(curve["variant"] == v) & (curve["size"] == s)]["n_train"]
            out[f"fleet/break_even_n/{v}"] = float(n.iloc[0]) if len(n) else float("nan")
    out["fleet/n_drivers"] = float(rows["driver"].nunique())
    return out


def log_fleet(cfg: DictConfig, fc: Any, es: Any, es_dir: Path, rows: pd.DataFrame, per: Any, pop: Any,
              skipped: pd.DataFrame, folds: dict[str, int], prior: Any, label: str,
              seconds: float, data_seconds: float = float("nan")) -> tuple[str, pd.DataFrame, dict[str, str | None]]:
    """Log the fleet job (parent run, children, tables, figure); returns (run id, curve, break-even)."""
    from copacc import tracking
    from copacc.evaluate.fleet import break_even, learning_curve, plot_learning_curve

    metric = fc.metric
    curve = learning_curve(rows, metric, n_boot=fc.n_boot, level=fc.level, seed=int(cfg.seed))
    be = {v: break_even(curve, v, metric) for v in ("personal", "prior")}
    failed = dict(per.errors)
    fit_errors = rows[(rows.get("error", pd.Series(dtype=str)).fillna("") != "")] if "error" in rows else rows.iloc[:0]
    tags = {**tracking.standard_tags(es.fingerprint, label), "app": "fleet", "engine": str(cfg.engine.backend),
            "engine_address": str(cfg.engine.address), "n_drivers": len(folds), "n_computed": len(per.computed),
            "n_reused": len(per.reused), "n_failed": len(failed), "failed_drivers": ",".join(sorted(failed)),
            "n_skipped": len(skipped), "skipped_drivers": ",".join(skipped["driver"].astype(str)),
            "break_even_personal": str(be["personal"]), "break_even_prior": str(be["prior"]),
            "eventset": str(es_dir), "config_label": label, "command": _command()}
    exp = fc.experiment
    with tracking.start_run(exp, run_name=f"fleet · {label} · {len(folds)} drivers · seed {int(cfg.seed)}",
                            tags=tags) as run:
        rid = run.info.run_id
        tracking.log_params({"seed": int(cfg.seed), "model": OmegaConf.to_container(cfg.model, resolve=True),
                             "fleet": OmegaConf.to_container(cfg.fleet, resolve=True),
                             "engine": OmegaConf.to_container(cfg.engine, resolve=True),
                             "protocol.train_modes": list(cfg.protocol.train_modes)})
        tracking.log_metrics({**fleet_metrics(rows, curve, metric, be), "time/fleet_s": seconds,
                             "time/data_s": data_seconds})
        for v in ("personal", "prior", "population"):
            g = curve[(curve["variant"] == v) & curve["mean"].notna() & curve["n_train"].notna()]
            for _, r in g.iterrows():
                tracking.log_metrics({f"curve/{v}/{metric}": r["mean"]}, step=int(round(r["n_train"])))
        with tempfile.TemporaryDirectory() as tmp:
            tmp = Path(tmp)
            tracking.log_table(rows, "fleet_drivers")
            tracking.log_table(curve, "learning_curve")
            tracking.log_table(pd.DataFrame({"driver": list(folds), "fold": list(folds.values())}), "driver_folds")
            tracking.log_table(pd.DataFrame({"sigma2": prior.sigma2, "tau2": prior.tau2}), "prior")
            tracking.log_table(skipped, "skipped_drivers")
            tracking.log_table(pd.DataFrame({"driver": list(failed), "error": list(failed.values())},
                                            columns=["driver", "error"]), "failures")
            if len(fit_errors):
                tracking.log_table(fit_errors[["driver", "variant", "size", "n_train", "error"]], "fit_errors")
            for p in plot_learning_curve(curve, metric, tmp / "learning_curve",
                                         title=f"{label}: {len(folds)} drivers, seed {int(cfg.seed)}"):
                tracking.log_figure(p)
        if len(folds) <= fc.max_child_runs:
            _children(exp, rid, rows, metric, seed=int(cfg.seed))
        else:
            _log.info("fleet: %d drivers > fleet.max_child_runs=%d: no child runs; the table fleet_drivers.csv "
                      "has every driver", len(folds), fc.max_child_runs)
    return rid, curve, be


def _children(exp: str, parent: str, rows: pd.DataFrame, metric: str, seed: int) -> None:
    from copacc import tracking
    cols = _metric_cols(rows)
    children = []
    for d, g in rows.groupby("driver", sort=True):
        m: dict[str, float] = {}
        for v in ("personal", "population", "prior"):
            h = g[(g["variant"] == v) & (g["size"] == ("-" if v == "population" else "all"))]
            if len(h):
                m.update({variant_key(v, c): float(h[c].iloc[0]) for c in cols if np.isfinite(h[c].iloc[0])})
        hist = {f"curve/{v}/{metric}": [(int(r["n_train"]), float(r[metric]))
                                        for _, r in g[(g["variant"] == v) & np.isfinite(g[metric])].iterrows()]
                for v in ("personal", "prior")}
        tags = {"driver": d, "app": "fleet"}
        errs = g[g["error"].fillna("") != ""]
        if len(errs):
            tags["fit_errors"] = "; ".join(f"{r['variant']}@{r['size']}: {r['error']}" for _, r in errs.iterrows())
        children.append({"name": f"{d} · seed {seed}", "tags": tags, "metrics": m, "histories": hist})
    tracking.log_child_runs(exp, parent, children)
    _log.info("fleet: %d child runs logged under %s", len(children), parent)
