"""The fleet task: a personal, a population and a population-prior model for every driver of a fleet.

:func:`run_fleet` takes a fleet EventSet (the twin with ``twin.n_drivers`` > 1, or real logs whose
trips table has a ``driver`` column) and, on the configured engine (:mod:`copacc.engine`):

1. splits each driver's training-mode events (``protocol.train_modes``) into a seeded training order
   and a held-out test set (:func:`copacc.evaluate.fleet.split_driver`); drivers with fewer than
   ``fleet.min_train_events`` training events are skipped and listed (tag ``skipped_drivers``,
   table ``skipped_drivers.csv``);
2. fits one **population** model per driver fold on the other folds' drivers (engine tasks keyed by
   fold, data fingerprint and config hash);
3. estimates the partial-pooling prior from every driver's training residuals under its population
   model (:func:`copacc.evaluate.fleet.shrinkage_prior`);
4. per driver (one engine task each, keyed by (driver, data fingerprint, config hash)): fits the
   **personal** model on its first n training events for every n of ``fleet.sizes`` and on all of
   them, scores the personal, population and **prior** predictions on its test events;
5. logs one MLflow parent run (experiment ``fleet.experiment``): the learning curve
   (``curve/<variant>/<metric>`` with the size's median training count as step; table
   ``learning_curve.csv``, figure), the break-even size, the per-driver table
   (``fleet_drivers.csv``) and the failures; and one child run per driver — the same metric names
   as a training run (``test/<subset>/<metric>`` for the personal model on all events,
   ``population/...`` and ``prior/...``) — unless the fleet has more than ``fleet.max_child_runs``
   drivers, where the table alone keeps the MLflow UI usable.

Task results are kept in ``fleet.task_dir`` (default ``<cache_dir>/fleet-tasks``) as each completes:
rerunning a job that crashed recomputes only the drivers that are missing. A driver whose task fails
is recorded with its error (tag ``failed_drivers``, table ``failures.csv``) and the job goes on.

Examples
--------
>>> FleetConfig(sizes=[5, 10]).size_labels()
['5', '10', 'all']
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

__all__ = ["FleetConfig", "FleetOutcome", "run_fleet", "population_task", "driver_task"]

_log = logging.getLogger("copacc.fleet")


@dataclass
class FleetConfig:
    """The fleet job's settings (``conf/fleet/default.yaml``; see the module docstring)."""

    sizes: list[int] = field(default_factory=lambda: [5, 10, 20, 40])
    test_size: float = 0.3
    min_train_events: int = 10
    population_folds: int = 5
    metric: str = "test/override/mse"
    n_boot: int = 2000
    level: float = 0.95
    max_child_runs: int = 500
    max_drivers: int | None = None
    task_dir: str | None = None
    experiment: str = "fleet"

    def validate(self) -> FleetConfig:
        def bad(key: str, value: Any, expected: str) -> ValueError:
            return ValueError(f"config key 'fleet.{key}': {value!r}, expected {expected}")
        if not self.sizes or any(not isinstance(n, int) or isinstance(n, bool) or n < 2 for n in self.sizes) \
                or sorted(set(self.sizes)) != list(self.sizes):
            raise bad("sizes", self.sizes, "a strictly increasing list of integers >= 2 (the curve adds 'all')")
        if not 0.0 < float(self.test_size) < 1.0:
            raise bad("test_size", self.test_size, "a share in (0, 1)")
        if not isinstance(self.min_train_events, int) or self.min_train_events < 2:
            raise bad("min_train_events", self.min_train_events, "an integer >= 2")
        if not isinstance(self.population_folds, int) or self.population_folds < 2:
            raise bad("population_folds", self.population_folds, "an integer >= 2")
        from copacc.evaluate.metrics import PROFILE_METRICS
        parts = str(self.metric).split("/")
        if len(parts) != 3 or parts[0] != "test" or parts[1] not in ("all", "override", "manual") \
                or parts[2] not in PROFILE_METRICS:
            raise bad("metric", self.metric, f"test/<all|override|manual>/<{'|'.join(PROFILE_METRICS)}>")
        if self.max_drivers is not None and (not isinstance(self.max_drivers, int) or self.max_drivers < 2):
            raise bad("max_drivers", self.max_drivers, "null or an integer >= 2")
        if self.max_drivers is not None and self.max_drivers < self.population_folds:
            raise bad("max_drivers", self.max_drivers, f"at least fleet.population_folds={self.population_folds} "
                      "(each population model leaves one fold of drivers out; the twin: twin.n_drivers=100)")
        if not isinstance(self.n_boot, int) or self.n_boot < 100:
            raise bad("n_boot", self.n_boot, "an integer >= 100")
        return self

    def size_labels(self) -> list[str]:
        return [str(n) for n in self.sizes] + ["all"]


@dataclass
class FleetOutcome:
    """What :func:`run_fleet` did."""

    run_id: str
    rows: pd.DataFrame
    curve: pd.DataFrame
    break_even: dict[str, str | None]
    computed: list[str]
    reused: list[str]
    failed: dict[str, str]
    skipped: pd.DataFrame
    seconds: float = 0.0


# -- engine tasks (module level: they are pickled to the workers) ------------------------------
#: the source code a fleet task runs (relative to the copacc package): this module's tasks, the evaluation
#: layer (the fleet's statistics and metrics; the package imports its protocol) and the models. The task
#: key digests these only, so an edit elsewhere (the twin, a page writer, the CLI) reuses every driver's
#: result; ``tests/run/test_fleet_app.py`` checks that every copacc module the tasks load lies inside.
FLEET_TASK_SOURCES: tuple[str, ...] = (
    "__init__.py", "resolvers.py", "run/__init__.py", "run/fleet.py", "evaluate", "zoo", "data/__init__.py",
    "data/channels.py", "data/eventset.py", "data/features.py", "data/profiles.py")


def fleet_code_digest() -> str:
    """The digest of :data:`FLEET_TASK_SOURCES` (part of every fleet task's key)."""
    from copacc.data.provenance import source_digest
    return source_digest(FLEET_TASK_SOURCES)


def _fit(model: Any, X: np.ndarray, A: np.ndarray, W: np.ndarray | None) -> Any:
    from sklearn.base import clone

    from copacc.zoo.base import needs_windows
    m = clone(model)
    return m.fit(X, A, windows=W) if needs_windows(m) else m.fit(X, A)


def _predict(model: Any, X: np.ndarray, W: np.ndarray | None) -> np.ndarray:
    from copacc.zoo.base import needs_windows
    return np.asarray(model.predict(X, windows=W) if needs_windows(model) else model.predict(X), float)


def population_task(item: dict[str, Any]) -> Any:
    """Fit the population model of one fold on the pooled training events of the other folds' drivers."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1):
        return _fit(item["model"], item["X"], item["A"], item.get("W"))


def driver_task(item: dict[str, Any]) -> list[dict[str, Any]]:
    """One driver: personal fits on the first n training events (every size and all), and the test
    metrics of the personal, population and prior predictions; a fit that fails gives a row with its
    ``error`` and NaN metrics (the other sizes still run)."""
    from threadpoolctl import threadpool_limits

    from copacc.evaluate.fleet import ShrinkagePrior, subset_metrics
    d = item["driver"]
    A_te, dur, mode = item["A_te"], item["dur_te"], item["mode_te"]
    prior = ShrinkagePrior(item["sigma2"], item["tau2"])
    n_tr = len(item["X_tr"])
    rows = [{"driver": d, "variant": "population", "size": "-", "n_train": 0, "n_test": len(A_te), "error": "",
             **subset_metrics(A_te, item["pop_te"], dur, mode)}]
    sizes = [(str(n), n) for n in item["sizes"] if n < n_tr] + [("all", n_tr)]
    for label, n in sizes:
        W = None if item.get("W_tr") is None else item["W_tr"][:n]
        rec = {"driver": d, "size": label, "n_train": n, "n_test": len(A_te)}
        try:
            with threadpool_limits(limits=1):
                m = _fit(item["model"], item["X_tr"][:n], item["A_tr"][:n], W)
                pred = _predict(m, item["X_te"], item.get("W_te"))
            rows.append({**rec, "variant": "personal", "error": "", **subset_metrics(A_te, pred, dur, mode)})
        except Exception as err:  # noqa: BLE001 - a fit that cannot be made at this size is a result
            rows.append({**rec, "variant": "personal", "error": f"{type(err).__name__}: {err}"[:500]})
        pred = item["pop_te"] + prior.offset(item["pop_res_tr"][:n])[None, :]
        rows.append({**rec, "variant": "prior", "error": "", **subset_metrics(A_te, pred, dur, mode)})
    return rows


# -- the job ---------------------------------------------------------------------------------------
def _plain(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if isinstance(node, DictConfig) else node


def _driver_splits(es: Any, modes: list[str], fc: FleetConfig, seed: int) -> tuple[dict[str, Any], pd.DataFrame]:
    """Each driver's train / test split of its events of ``modes`` (drivers in sorted order, at most
    ``fc.max_drivers``), and the drivers skipped (too few training events, no test event) with the reason."""
    from copacc.evaluate.fleet import split_driver
    rows_tm = np.flatnonzero(np.isin(es.mode, modes))
    drivers_all = sorted(set(es.driver[rows_tm].tolist()))
    if fc.max_drivers is not None:
        drivers_all = drivers_all[: fc.max_drivers]
    splits, skipped = {}, []
    for i, d in enumerate(drivers_all):
        r = rows_tm[es.driver[rows_tm] == d]
        sp = split_driver(d, r, es.mode[r], fc.test_size, seed=seed * 100003 + i)
        if len(sp.train) < fc.min_train_events or len(sp.test) == 0:
            skipped.append({"driver": d, "n_events": len(r), "reason":
                            f"{len(sp.train)} training event(s) (< fleet.min_train_events={fc.min_train_events})"
                            if len(sp.train) < fc.min_train_events else "no test event"})
            continue
        splits[d] = sp
    for s in skipped:
        _log.warning("fleet: driver %s skipped: %s", s["driver"], s["reason"])
    return splits, pd.DataFrame(skipped, columns=["driver", "n_events", "reason"])


def run_fleet(cfg: DictConfig) -> FleetOutcome:
    """Run the fleet job of ``cfg`` (root config with ``fleet`` and ``engine``); see the module docstring."""
    from hydra.utils import instantiate

    from copacc.engine import TaskStore, run_keyed
    from copacc.evaluate.fleet import driver_folds, shrinkage_prior
    from copacc.run.data import get_eventset
    from copacc.run.models import model_label

    t0 = time.time()
    fc: FleetConfig = instantiate(cfg.fleet).validate() if not isinstance(cfg.fleet, FleetConfig) else cfg.fleet
    if cfg.get("logs") is None and cfg.get("eventset") is None and int(cfg.twin.n_drivers) < fc.population_folds:
        raise ValueError(f"config key 'twin.n_drivers': {int(cfg.twin.n_drivers)}, expected at least "
                         f"fleet.population_folds={fc.population_folds} for the fleet job (the fleet: twin.n_drivers=100)")
    engine = instantiate(cfg.engine)
    modes = list(cfg.protocol.train_modes)
    model = instantiate(cfg.model)
    store = TaskStore(Path(fc.task_dir) if fc.task_dir else Path(cfg.cache_dir) / "fleet-tasks")
    with engine:
        es, ds, es_dir = get_eventset(cfg, engine=engine)
        t_data = time.time() - t0                            # the twin / EventSet: cached, resumed or built
        splits, skipped_df = _driver_splits(es, modes, fc, int(cfg.seed))
        drivers = list(splits)
        if len(drivers) < fc.population_folds:
            raise ValueError(f"{es_dir}: {len(drivers)} usable driver(s) (drivers in the EventSet: "
                             f"{len(set(es.driver.tolist()))}); the fleet job needs at least fleet.population_folds="
                             f"{fc.population_folds} (the twin: twin.n_drivers=100; real logs: a 'driver' column "
                             f"in the trips table)")
        folds = driver_folds(drivers, fc.population_folds, seed=int(cfg.seed))
        from copacc.zoo.base import needs_windows
        W = es.windows if needs_windows(model) else None     # (N, C, T) float32: sent to the workers only if read
        base = {"model": _plain(cfg.model), "seed": int(cfg.seed), "train_modes": modes, "test_size": fc.test_size,
                "min_train_events": fc.min_train_events, "folds": fc.population_folds, "drivers": drivers,
                "code": fleet_code_digest()}
        fp = es.fingerprint
        # 2. population models, one per fold
        pop_items = {}
        for f in range(fc.population_folds):
            idx = np.concatenate([splits[d].train for d in drivers if folds[d] != f])
            pop_items[f"fold{f}"] = {"model": model, "X": es.contexts[idx], "A": es.profiles[idx],
                                     "W": None if W is None else W[idx]}
        pop = run_keyed(engine, store, population_task, pop_items, fp, {**base, "stage": "population"},
                        desc="fleet: population models")
        if pop.errors:
            f, err = next(iter(pop.errors.items()))
            raise RuntimeError(f"fleet: the population model of {f} could not be fitted: {err.strip().splitlines()[-1]}")
        # 3. the prior from every driver's training residuals under its own fold's population model
        pop_te, res_tr = {}, {}
        for d in drivers:
            m, sp = pop.values[f"fold{folds[d]}"], splits[d]
            pop_te[d] = _predict(m, es.contexts[sp.test], None if W is None else W[sp.test])
            res_tr[d] = es.profiles[sp.train] - _predict(m, es.contexts[sp.train], None if W is None else W[sp.train])
        prior = shrinkage_prior(res_tr)
        # 4. one task per driver
        items = {}
        for d in drivers:
            sp = splits[d]
            items[d] = {"driver": d, "model": model, "sizes": list(fc.sizes), "sigma2": prior.sigma2, "tau2": prior.tau2,
                        "X_tr": es.contexts[sp.train], "A_tr": es.profiles[sp.train],
                        "W_tr": None if W is None else W[sp.train], "X_te": es.contexts[sp.test],
                        "A_te": es.profiles[sp.test], "W_te": None if W is None else W[sp.test],
                        "dur_te": es.durations_s[sp.test], "mode_te": es.mode[sp.test],
                        "pop_te": pop_te[d], "pop_res_tr": res_tr[d]}
        per = run_keyed(engine, store, driver_task, items, fp,
                        {**base, "stage": "driver", "sizes": list(fc.sizes), "population": sorted(pop.keys.values())},
                        desc="fleet: drivers")
    rows = pd.DataFrame([r for d in drivers if d in per.values for r in per.values[d]])
    from copacc.run.fleet_report import log_fleet
    run_id, curve, be = log_fleet(cfg, fc, es, es_dir, rows, per, pop, skipped_df, folds, prior, model_label(cfg),
                                  seconds=time.time() - t0, data_seconds=t_data)
    _log.info("fleet: %d drivers (%d computed, %d reused, %d failed, %d skipped) in %.0f s; break-even %s",
              len(drivers), len(per.computed), len(per.reused), len(per.errors), len(skipped_df), time.time() - t0, be)
    return FleetOutcome(run_id, rows, curve, be, per.computed, per.reused, per.errors, skipped_df,
                        seconds=time.time() - t0)
