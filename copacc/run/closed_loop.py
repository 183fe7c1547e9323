"""The closed-loop task: re-run the twin's shared-control trip with a personalised ACC (``copacc.cli.closed_loop``).

:func:`run_closed_loop` takes the configured twin data set (cached), re-creates the encounters of
its shared-control trip exactly (:func:`copacc.data.twin.dataset.trip_encounters`) and simulates
them once per controller, all in one batch (:mod:`copacc.evaluate.closed_loop`): ``generic``,
``<model>`` (``model=…``, the hybrid by default), every name of ``closed_loop.baselines`` (the MLP,
the end-to-end baseline with the lowest override MSE in ``docs/results.md``) and ``oracle``.

**Cross-fitting.** The trip's override events are training events of the predictors; a model that
drove an overtake it was fitted on would be graded on its own training data. So the trip's events are
split into ``closed_loop.n_folds`` folds; for each fold, every predictor (and the duration model) is
fitted on the training-mode events (``protocol.train_modes``) minus that fold's events, and drives
only that fold's overtakes. The folds' fits run in ``n_jobs`` processes.

Known answer, checked in every run: the ``generic`` controller reproduces the trip as logged (the same
encounters complete and the same ones are overridden); otherwise the task stops with an error.

Logged to MLflow: ``closed_loop/<controller>/<metric>`` (:data:`copacc.evaluate.closed_loop.CLOSED_LOOP_METRICS`,
bootstrap intervals ``_lo`` / ``_hi``), ``closed_loop/<controller>/override_rate_reduction`` (paired with
the generic ACC, with interval), the per-overtake table ``closed_loop_episodes.csv`` and a figure.

Examples
--------
>>> fold_of(np.array([True, False, True, False, True, False]), 2, seed=0).tolist()
[1, 1, 0, 0, 0, 1]
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig

__all__ = ["ClosedLoopOutcome", "run_closed_loop", "simulate_controllers", "fold_of"]

_log = logging.getLogger("copacc.closed_loop")


@dataclass
class ClosedLoopOutcome:
    """What :func:`run_closed_loop` measured."""

    run_id: str
    metrics: dict[str, float]
    episodes: pd.DataFrame
    controllers: list[str]
    seconds: float
    timings: dict[str, float] = field(default_factory=dict)


def fold_of(overridden: np.ndarray, n_folds: int, seed: int) -> np.ndarray:
    """The fold of each event: stratified by override, shuffled with ``seed`` (plain K-fold when a class is too small)."""
    from sklearn.model_selection import KFold, StratifiedKFold
    y = np.asarray(overridden, int)
    counts = np.bincount(y, minlength=2)
    split = StratifiedKFold(n_folds, shuffle=True, random_state=seed) if counts.min() >= n_folds else \
        KFold(n_folds, shuffle=True, random_state=seed)
    fold = np.empty(len(y), int)
    for f, (_, te) in enumerate(split.split(np.zeros(len(y)), y)):
        fold[te] = f
    return fold


def _fit_fold(model: Any, es: Any, train: np.ndarray, test: np.ndarray, neighbours: int) -> tuple[np.ndarray, np.ndarray]:
    """Fit ``model`` and a duration model on ``train``; their profiles and durations for ``test``."""
    from threadpoolctl import threadpool_limits

    from copacc.evaluate.closed_loop import DurationModel
    from copacc.run.models import fit_predictor, predict_rows
    with threadpool_limits(limits=1, user_api="openmp"):
        fit_predictor(model, es, train)
        dur = DurationModel(neighbours).fit(es.contexts[train], es.durations_s[train])
        return predict_rows(model, es, test), dur.predict(es.contexts[test])


def simulate_controllers(tcfg: Any, seed: int, trip: str, references: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
                         ) -> tuple[Any, int]:
    """Simulate the trip's encounters under ``generic`` plus every controller of ``references``.

    ``references[name] = (positions, profiles, durations, assist_time_gap_s, keep_cruise)``: the
    encounters (positions in the trip's encounter list) the controller gives a reference to, the
    overtaking assist's time gap while it is on (NaN: no assist) and whether the reference only opens
    the assist window (the generic cruise law kept). Returns the batch result and the number of
    encounters per controller (column ``c * n + position`` is controller ``c``'s encounter).
    """
    from copacc.data.twin.dataset import trip_encounters
    from copacc.data.twin.scenario import concat_encounters
    from copacc.data.twin.simulate import simulate_batch
    from copacc.evaluate.closed_loop import ReferenceTable
    enc, drv, seeds = trip_encounters(tcfg, seed, trip)
    n, C = enc.n, 1 + len(references)
    L = max([r[1].shape[1] for r in references.values()] or [2])
    P = np.full((C * n, L), np.nan)
    D = np.full(C * n, np.nan)
    G = np.full(C * n, np.nan)
    K = np.zeros(C * n, bool)
    mask = np.zeros(C * n, bool)
    for ci, (pos, prof, dur, gap_s, keep) in enumerate(references.values(), start=1):
        cols = ci * n + np.asarray(pos, int)
        prof = np.asarray(prof, float)              # (m, L_c), resampled onto the common L
        grid = np.linspace(0.0, 1.0, prof.shape[1])
        P[cols] = np.array([np.interp(np.linspace(0.0, 1.0, L), grid, p) for p in prof]).reshape(len(cols), L)
        D[cols] = dur
        G[ci * n:(ci + 1) * n] = gap_s
        K[ci * n:(ci + 1) * n] = keep
        mask[cols] = True
    res = simulate_batch(concat_encounters([enc] * C), tcfg, drv, np.tile(seeds, C),
                         policy=ReferenceTable(P, D), policy_mask=mask, reference_time_gap_s=G,
                         reference_keep_cruise=K)
    return res, n


def _cross_fitted_references(cfg: DictConfig, ccfg: Any, pcfg: Any, es: Any, truth: pd.DataFrame, rows: np.ndarray,
                              label: str) -> tuple[dict[str, tuple], np.ndarray]:
    """Each predictor's reference for every event of the trip, fitted without the event's fold (plus the
    oracle: the driver's own wish), as ``{name: (episode positions, profiles, durations, time gap,
    assist alone)}``, and the events' folds."""
    from hydra.utils import instantiate
    from joblib import Parallel, delayed
    from sklearn.base import clone

    from copacc.run.models import instantiate_model
    names = [label] + [b for b in ccfg.baselines if b != label]
    protos = {label: instantiate(cfg.model), **{b: instantiate_model(b, int(cfg.seed)) for b in names[1:]}}
    fold = fold_of(truth.overridden.to_numpy(), int(ccfg.n_folds), int(cfg.seed))
    base = np.isin(es.mode, list(pcfg.train_modes))
    jobs = []
    for f in range(int(ccfg.n_folds)):
        held = rows[(fold == f) & (rows >= 0)]
        train = np.flatnonzero(base & ~np.isin(np.arange(es.n), held))
        for name in names:
            jobs.append((name, f, held, train))
    done = Parallel(n_jobs=int(cfg.n_jobs))(delayed(_fit_fold)(clone(protos[name]), es, train, held,
                                                              int(ccfg.duration_neighbours))
                                            for name, f, held, train in jobs)
    pos_of_row = {int(r): int(p) for r, p in zip(rows, truth.episode) if r >= 0}
    refs: dict[str, list] = {n_: [[], [], []] for n_ in names}
    for (name, _f, held, _tr), (prof, dur) in zip(jobs, done):
        refs[name][0].extend(pos_of_row[int(r)] for r in held)
        refs[name][1].append(prof)
        refs[name][2].append(dur)
    references = {n_: (np.array(v[0], int), np.vstack(v[1]), np.concatenate(v[2]), np.nan, False)
                  for n_, v in refs.items()}
    references["oracle"] = (truth.episode.to_numpy(int), np.stack(truth.desired_profile.to_numpy()),
                            truth.duration_s.to_numpy(float), np.nan, False)
    return references, fold


def run_closed_loop(cfg: DictConfig, run_dir: Path | None = None) -> ClosedLoopOutcome:
    """Cross-fit the predictors, simulate every controller, check the known answer, log (module docstring)."""
    from hydra.utils import instantiate

    from copacc.app_configs import check_config
    from copacc.data.twin.dataset import chosen_episodes
    from copacc.evaluate.closed_loop import episode_metrics
    from copacc.run.data import build_twin_config, get_eventset
    from copacc.run.models import model_label

    check_config(cfg)
    if cfg.get("logs") or cfg.get("eventset"):
        raise ValueError("closed_loop needs the digital twin (it re-simulates a trip): config keys 'logs' / "
                         "'eventset' must be null")
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    ccfg, pcfg = instantiate(cfg.closed_loop), instantiate(cfg.protocol)
    tcfg = build_twin_config(cfg)
    trip = ccfg.trip or next((k for k, t in tcfg.trips.items() if t.type == "shared"), None)
    if trip is None or trip not in tcfg.trips or tcfg.trips[trip].type != "shared":
        raise ValueError(f"closed_loop.trip = {ccfg.trip!r}: expected a shared-control trip of twin.trips "
                         f"({ {k: t.type for k, t in tcfg.trips.items()} })")
    es, ds, es_dir = get_eventset(cfg, quiet=True)
    timings["data"] = time.perf_counter() - t_start
    trip_id = f"d000_{trip}"
    truth = ds.events[ds.events.trip == trip_id].sort_values("event").reset_index(drop=True)
    if "episode" not in truth.columns:
        raise ValueError(f"{ds.root}: the twin data set has no 'episode' column in truth/events.parquet (written by "
                         "an older copacc); simulate it again with force=true")
    if tcfg.n_drivers > 1:
        _log.info("closed loop: driver d000 of the fleet of %d", tcfg.n_drivers)
    where = {(str(t), int(e)): i for i, (t, e) in enumerate(zip(es.trip, es.event))}
    rows = np.array([where.get((trip_id, int(e)), -1) for e in truth.event])
    if (rows < 0).any():
        _log.warning("closed loop: %d event(s) of %s have no EventSet row (skipped by the build): the predictors "
                     "cannot see their context and the generic ACC drives them", int((rows < 0).sum()), trip_id)
    label = model_label(cfg)
    t = time.perf_counter()
    references, fold = _cross_fitted_references(cfg, ccfg, pcfg, es, truth, rows, label)
    timings["fit"] = time.perf_counter() - t
    if ccfg.assist_time_gap_s is not None:
        # every reference again with the overtaking assist, and the assist alone (the generic cruise law
        # over the duration model's window): the control that tells personalisation from the assist
        g = float(ccfg.assist_time_gap_s)
        pos, prof, dur = references[label][:3]
        assisted = {"generic_assist": (pos, np.zeros_like(prof), dur, g, True)}
        assisted.update({f"{k}_assist": (*v[:3], g, False) for k, v in references.items()})
        references.update(assisted)
    t = time.perf_counter()
    res, n = simulate_controllers(tcfg, int(cfg.seed), trip, references)
    timings["simulate"] = time.perf_counter() - t
    controllers = ["generic", *references]
    positions = truth.episode.to_numpy(int)
    # the known answer: without a reference, the trip as logged
    if not (np.array_equal(chosen_episodes(res.complete[:n], len(truth)), positions)
            and np.array_equal(res.overridden[positions], truth.overridden.to_numpy(bool))):
        raise RuntimeError(f"closed loop: the generic ACC did not reproduce trip {trip_id} of {ds.root} (the twin's "
                           "code or config changed since the data set was simulated? force=true re-simulates it)")
    margin = tcfg.acc.reference_speed_margin_kmh / 3.6
    t = time.perf_counter()
    tables = []
    for ci, name in enumerate(controllers):
        per = episode_metrics(res, ci * n + positions, margin)
        per.insert(0, "controller", name)
        per.insert(1, "event", truth.event.to_numpy())
        per.insert(2, "fold", fold)
        per.insert(3, "has_context", rows >= 0)
        tables.append(per)
    episodes = pd.concat(tables, ignore_index=True)
    metrics = _metrics(episodes, controllers, ccfg, int(cfg.seed))
    metrics["closed_loop/check/generic_reproduces_trip"] = 1.0
    timings["metrics"] = time.perf_counter() - t
    run_id = _log_run(cfg, episodes, metrics, controllers, label, ds, es, es_dir, trip_id, run_dir, timings)
    return ClosedLoopOutcome(run_id, metrics, episodes, controllers, time.perf_counter() - t_start, timings)


def _metrics(episodes: pd.DataFrame, controllers: list[str], ccfg: Any, seed: int) -> dict[str, float]:
    from copacc.evaluate.closed_loop import summarise
    out: dict[str, float] = {}
    gen = episodes[episodes.controller == "generic"]["overridden"].to_numpy(float)
    rng = np.random.default_rng(seed)
    for name in controllers:
        per = episodes[episodes.controller == name]
        out.update(summarise(per, name, int(ccfg.n_boot), float(ccfg.level), seed))
        out[f"closed_loop/{name}/no_context"] = float((~per["has_context"]).sum()) if name not in ("generic", "oracle") else 0.0
        if name != "generic":
            d = gen - per["overridden"].to_numpy(float)          # paired with the generic ACC, per overtake
            boot = rng.choice(d, (int(ccfg.n_boot), len(d))).mean(axis=1)
            a = (1 - float(ccfg.level)) / 2
            out[f"closed_loop/{name}/override_rate_reduction"] = float(d.mean())
            out[f"closed_loop/{name}/override_rate_reduction_lo"] = float(np.quantile(boot, a))
            out[f"closed_loop/{name}/override_rate_reduction_hi"] = float(np.quantile(boot, 1 - a))
    return out


def _log_run(cfg: DictConfig, episodes: pd.DataFrame, metrics: dict[str, float], controllers: list[str], label: str,
             ds: Any, es: Any, es_dir: Path, trip_id: str, run_dir: Path | None, timings: dict[str, float]) -> str:
    from omegaconf import OmegaConf

    from copacc import plots_counterfactual, tracking
    tags = {**tracking.standard_tags(es.fingerprint, label), "task": "closed_loop", "trip": trip_id,
            "eventset": str(es_dir), "twin_fingerprint": ds.fingerprint}
    plain = OmegaConf.to_container(cfg, resolve=True)
    out = Path(run_dir or ".") / "figures"
    with tracking.start_run(str(cfg.experiment_name), run_name=f"closed loop · {label} · seed {cfg.seed}",
                            tags=tags) as active:
        tracking.log_params({"seed": plain["seed"], "model": plain["model"], "closed_loop": plain["closed_loop"],
                             "protocol": {"train_modes": plain["protocol"]["train_modes"]},
                             "data": {"twin_fingerprint": ds.fingerprint, "eventset": str(es_dir)}})
        tracking.log_metrics(metrics)
        tracking.log_table(episodes, "closed_loop_episodes")
        with plots_counterfactual.captioned(f"run {active.info.run_id[:8]} · closed loop · {label} · seed {cfg.seed}"):
            tracking.log_figure(plots_counterfactual.plot_closed_loop(episodes, controllers, out / "closed_loop.png"))
        tracking.log_metrics({f"time/{k}_s": v for k, v in timings.items()})
        return active.info.run_id
