"""The validation task: does the model personalise where the driver could not? (``copacc.cli.validate``)

:func:`run_validation` fits the configured model (``model=…``, any of the zoo), a duration model
and every end-to-end baseline of ``validate.baselines`` on the training-mode events
(``protocol.train_modes``: manual and override) — the forced-ACC events are never trained on — and
measures on the forced-ACC events (:mod:`copacc.evaluate.counterfactual`):

1. the **potential-override** events: the rule learnt from the override events' contexts, how many
   forced-ACC events it selects (``validate/rule/n_selected`` of ``validate/rule/n_forced``) and, on the
   twin, how well it agrees with the truth (the driver's press rule evaluated in the forced trip,
   ``would_override``: ``validate/rule/truth_precision``, ``validate/rule/truth_recall``);
2. the **distributional validation**: groups ``baseline`` / ``override`` / ``predicted`` on velocity
   gained, peak acceleration and maximum jerk (``validate/<group>/<quantity>``), each group's
   Wasserstein distance and KS statistic to the actual overrides with bootstrap intervals, box plots;
3. **context-matched pairs** of potential-override and override events, the paper's three-row figure;
4. on the twin, **against the truth**: on every potential-override event, the errors against the
   driver's desired profile of the ACC's executed profile, of the model and of every baseline
   (``validate/truth/<name>/<metric>``), and the headline ratios ``validate/truth/<name>/mae_ratio_to_acc``
   (model MAE / ACC MAE, with a bootstrap interval over events) and ``.../dtw_ratio_to_acc``; and the
   onset of the override events: the mean executed acceleration (what every model learns) beside the
   mean desired one at ``ONSET_TIMES_S`` after t0 (``validate/truth/onset/{executed,desired}_at_<t>s``).

A predicted profile is placed in physical time with the duration model's duration (the ACC's pass
in a forced-ACC event is slower than the driver's would have been).

Examples
--------
>>> ratio_interval(np.array([1.0, 2.0]), np.array([2.0, 4.0]), n_boot=50, level=0.9, seed=0)
(0.5, 0.5, 0.5)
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

__all__ = ["ValidationOutcome", "run_validation", "ratio_interval", "ONSET_TIMES_S"]

_log = logging.getLogger("copacc.validate")
#: times after t0 (s) at which the executed override profiles are compared with the driver's wish
ONSET_TIMES_S = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0)


@dataclass
class ValidationOutcome:
    """What :func:`run_validation` measured."""

    run_id: str
    metrics: dict[str, float]
    rule: str
    events: pd.DataFrame
    truth: pd.DataFrame | None
    pairs: pd.DataFrame
    seconds: float
    timings: dict[str, float] = field(default_factory=dict)


def ratio_interval(num: np.ndarray, den: np.ndarray, n_boot: int, level: float, seed: int) -> tuple[float, float, float]:
    """mean(num) / mean(den) and its percentile bootstrap interval over paired events."""
    rng = np.random.default_rng(seed)
    num, den = np.asarray(num, float), np.asarray(den, float)
    ok = np.isfinite(num) & np.isfinite(den)
    if ok.sum() < 2:
        return float("nan"), float("nan"), float("nan")
    num, den = num[ok], den[ok]
    idx = rng.integers(0, len(num), (n_boot, len(num)))
    boot = num[idx].mean(axis=1) / den[idx].mean(axis=1)
    a = (1 - level) / 2
    return float(num.mean() / den.mean()), float(np.quantile(boot, a)), float(np.quantile(boot, 1 - a))


def _fit(model: Any, es: Any, train: np.ndarray, test: np.ndarray) -> np.ndarray:
    from threadpoolctl import threadpool_limits

    from copacc.run.models import fit_predictor, predict_rows
    with threadpool_limits(limits=1, user_api="openmp"):
        fit_predictor(model, es, train)
        return predict_rows(model, es, test)


def run_validation(cfg: DictConfig, run_dir: Path | None = None) -> ValidationOutcome:
    """Fit, select, compare, pair, check against the truth and log (module docstring)."""
    from hydra.utils import instantiate
    from joblib import Parallel, delayed

    from copacc.app_configs import check_config
    from copacc.evaluate.closed_loop import DurationModel
    from copacc.evaluate.counterfactual import (
        PotentialOverrideRule,
        compare_groups,
        group_descriptors,
        matched_pairs,
    )
    from copacc.run.data import get_eventset
    from copacc.run.models import instantiate_model, model_label

    check_config(cfg)
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    vcfg, pcfg = instantiate(cfg.validate), instantiate(cfg.protocol)
    es, ds, es_dir = get_eventset(cfg, quiet=True)
    timings["data"] = time.perf_counter() - t_start
    train = np.flatnonzero(np.isin(es.mode, list(pcfg.train_modes)))
    ovr, forced = np.flatnonzero(es.mode == "override"), np.flatnonzero(es.mode == "forced_acc")
    for what, idx in (("override", ovr), ("forced_acc", forced), (f"training-mode ({list(pcfg.train_modes)})", train)):
        if len(idx) < 2:
            raise ValueError(f"validation needs >= 2 {what} events; the EventSet {es_dir} has {len(idx)} "
                             f"(modes: {dict(zip(*np.unique(es.mode, return_counts=True)))})")
    rule = PotentialOverrideRule(vcfg.rule_features, vcfg.rule_quantile).fit(es.contexts[ovr], es.feature_names)
    pot = forced[rule.select(es.contexts[forced])]
    metrics: dict[str, float] = {"validate/rule/n_forced": float(len(forced)), "validate/rule/n_selected": float(len(pot)),
                                 "validate/rule/share_selected": len(pot) / len(forced)}
    _log.info("potential-override rule: %s; selects %d of %d forced-ACC events", rule.describe(), len(pot), len(forced))
    if len(pot) < 2:
        raise ValueError(f"the potential-override rule selects {len(pot)} of {len(forced)} forced-ACC events: too few to "
                         f"compare (rule: {rule.describe()}); widen validate.rule_quantile or change validate.rule_features")
    label = model_label(cfg)
    names = [label] + [b for b in vcfg.baselines if b != label]
    models = {label: instantiate(cfg.model), **{b: instantiate_model(b, int(cfg.seed)) for b in names[1:]}}
    t = time.perf_counter()
    preds = Parallel(n_jobs=int(cfg.n_jobs))(delayed(_fit)(models[n], es, train, pot) for n in names)
    predicted = dict(zip(names, preds))
    dur = DurationModel(int(cfg.closed_loop.duration_neighbours)).fit(es.contexts[train], es.durations_s[train])
    d_pred = dur.predict(es.contexts[pot])
    timings["fit"] = time.perf_counter() - t
    groups = {"baseline": group_descriptors(es.profiles[pot], es.durations_s[pot]),
              "override": group_descriptors(es.profiles[ovr], es.durations_s[ovr]),
              "predicted": group_descriptors(predicted[label], d_pred)}
    metrics.update(compare_groups(groups, "override", int(vcfg.n_boot), float(vcfg.level), int(cfg.seed)))
    pairs = matched_pairs(es.contexts[pot], es.contexts[ovr], es.feature_names, vcfg.pair_features,
                          float(vcfg.pair_max_distance), int(vcfg.n_pairs))
    metrics["validate/pairs/n_pairs"] = float(len(pairs))
    events = pd.DataFrame({"trip": es.trip[pot], "event": es.event[pot], "predicted_duration_s": d_pred,
                           "duration_s": es.durations_s[pot]})
    for g in ("baseline", "predicted"):
        for q, col in groups[g].items():
            events[f"{g}_{q}"] = col.to_numpy()
    truth_df = None
    if ds is not None:
        truth_df = _against_truth(ds, es, pot, predicted, d_pred, forced, metrics, vcfg, int(cfg.seed))
    t = time.perf_counter()
    run_id = _log_run(cfg, metrics, rule, events, truth_df, pairs, groups, es, pot, ovr, predicted[label], d_pred,
                      label, es_dir, ds, run_dir, timings)
    timings["logging"] = time.perf_counter() - t
    return ValidationOutcome(run_id, metrics, rule.describe(), events, truth_df, pairs, time.perf_counter() - t_start, timings)


def _against_truth(ds: Any, es: Any, pot: np.ndarray, predicted: dict[str, np.ndarray], d_pred: np.ndarray,
                   forced: np.ndarray, metrics: dict[str, float], vcfg: Any, seed: int) -> pd.DataFrame:
    """Twin only: the rule against ``would_override`` and every candidate against the desired profiles."""
    from copacc.evaluate.counterfactual import truth_errors
    ev = ds.events.set_index(["trip", "event"])
    key = pd.MultiIndex.from_arrays([es.trip[forced], es.event[forced]])
    would = ev.loc[key, "would_override"].to_numpy(bool)
    sel = np.isin(forced, pot)
    metrics["validate/rule/truth_precision"] = float(would[sel].mean()) if sel.any() else float("nan")
    metrics["validate/rule/truth_recall"] = float(sel[would].mean()) if would.any() else float("nan")
    # what the models learn (the executed override) against what the driver wanted, in the first seconds
    o = np.flatnonzero(es.mode == "override")
    want = np.stack(ev.loc[pd.MultiIndex.from_arrays([es.trip[o], es.event[o]]), "desired_profile"].to_numpy())
    for t in ONSET_TIMES_S:
        frac = np.minimum(t / es.durations_s[o], 1.0)
        grid = np.linspace(0.0, 1.0, es.L)
        metrics[f"validate/truth/onset/executed_at_{t:g}s"] = float(np.mean(
            [np.interp(f, grid, a) for f, a in zip(frac, es.profiles[o])]))
        metrics[f"validate/truth/onset/desired_at_{t:g}s"] = float(np.nanmean(
            [np.interp(f, np.linspace(0.0, 1.0, want.shape[1]), w) for f, w in zip(frac, want)]))
    rows = ev.loc[pd.MultiIndex.from_arrays([es.trip[pot], es.event[pot]])]
    desired = np.stack(rows["desired_profile"].to_numpy())
    true_dur = rows["duration_s"].to_numpy(float)
    cands = {"acc": es.profiles[pot], **predicted}
    per, H = truth_errors(desired, true_dur, cands, d_pred)
    table = pd.DataFrame({"trip": es.trip[pot], "event": es.event[pot], "window_s": H})
    for name, m in per.items():
        for k, v in m.items():
            metrics[f"validate/truth/{name}/{k}"] = float(np.nanmean(v))
            table[f"{name}_{k}"] = v
        if name != "acc":
            for k in ("mae", "dtw"):
                r, lo, hi = ratio_interval(m[k], per["acc"][k], int(vcfg.n_boot), float(vcfg.level), seed)
                metrics[f"validate/truth/{name}/{k}_ratio_to_acc"] = r
                metrics[f"validate/truth/{name}/{k}_ratio_to_acc_lo"] = lo
                metrics[f"validate/truth/{name}/{k}_ratio_to_acc_hi"] = hi
    return table


def _log_run(cfg: DictConfig, metrics: dict[str, float], rule: Any, events: pd.DataFrame, truth_df: pd.DataFrame | None,
             pairs: pd.DataFrame, groups: dict[str, pd.DataFrame], es: Any, pot: np.ndarray, ovr: np.ndarray,
             pred: np.ndarray, d_pred: np.ndarray, label: str, es_dir: Path, ds: Any, run_dir: Path | None,
             timings: dict[str, float]) -> str:
    from omegaconf import OmegaConf

    from copacc import plots_counterfactual as pc
    from copacc import tracking
    from copacc.data.profiles import descriptors
    tags = {**tracking.standard_tags(es.fingerprint, label), "task": "validate", "eventset": str(es_dir),
            "potential_override_rule": rule.describe()[:5000]}
    if ds is not None:
        tags["twin_fingerprint"] = ds.fingerprint
    plain = OmegaConf.to_container(cfg, resolve=True)
    out = Path(run_dir or ".") / "figures"
    with tracking.start_run(str(cfg.experiment_name), run_name=f"validate · {label} · seed {cfg.seed}", tags=tags) as active:
        tracking.log_params({"seed": plain["seed"], "model": plain["model"], "validate": plain["validate"],
                             "protocol": {"train_modes": plain["protocol"]["train_modes"]},
                             "data": {"eventset": str(es_dir), "fingerprint": es.fingerprint}})
        tracking.log_metrics(metrics)
        tracking.log_text(rule.describe() + "\n", "potential_override_rule.txt")
        tracking.log_table(events, "validate_events")
        tracking.log_table(pairs, "validate_pairs")
        if truth_df is not None:
            tracking.log_table(truth_df, "validate_truth")
        with pc.captioned(f"run {active.info.run_id[:8]} · validate · {label} · seed {cfg.seed}"):
            tracking.log_figure(pc.plot_distributions(groups, out / "validate_distributions.png"))
            if len(pairs):
                ai, bi = pot[pairs["a"].to_numpy()], ovr[pairs["b"].to_numpy()]
                pi = pairs["a"].to_numpy()
                tracking.log_figure(pc.plot_matched_pairs(es, ai, bi, pred[pi], d_pred[pi], pairs["distance"].to_numpy(),
                                                          list(cfg.validate.pair_features), np.concatenate([pot, ovr]),
                                                          descriptors, out / "validate_pairs.png"))
        tracking.log_metrics({f"time/{k}_s": v for k, v in timings.items()})
        return active.info.run_id
