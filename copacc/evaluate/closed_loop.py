"""Closed loop on the twin: a shared-control trip re-run with the ACC driven by a personalised reference.

The twin's ACC has a reference hook (:class:`copacc.data.twin.acc.AccReferencePolicy`): at the start
of every overtake (t0) a policy hands it an acceleration profile and a duration, which replaces the
cruise law over the passing phase; the following law, the acceleration, jerk and speed limits and
collision avoidance still apply, and a reference that cannot be a profile is refused (the generic
law drives that overtake) — :mod:`copacc.data.twin.acc`. The simulated driver is the same as in the
data: they press the throttle when the ACC falls short of what they want.

Controllers, each run on the same encounters (same seeds) in one batch:

* ``generic`` — no reference: the trip as it was logged (a known answer: its override rate is the
  trip's);
* one per predictor — the ProfilePredictor's profile for the event's context and the duration of
  :class:`DurationModel`; the context is the event's 11 features as the EventSet has them, i.e.
  computed from the car's logged, noisy channels over [t0 - 5 s, t0], which the re-run leaves
  unchanged (the controllers differ only from t0 on);
* ``oracle`` — the driver's own desired profile of the event (the twin's truth) over its logged duration;
* ``<controller>_assist`` — the same references with the ACC's overtaking assist (only collision
  avoidance inside a shorter time gap holds the reference back, :mod:`copacc.data.twin.acc`), and
  ``generic_assist`` — the assist alone, the generic cruise law kept: the control that separates
  what personalisation adds from what the assist adds.

Per episode (:func:`episode_metrics`): whether the driver overrode, time to complete the pass
(t_end - t0, s), the executed profile's maximum jerk (m/s³, :func:`copacc.data.profiles.descriptors`),
the minimum time headway (s) and time-to-collision (s) to the in-lane target from t0 to the end of
the episode, a collision (a longitudinal clearance <= 0 to any laterally overlapping vehicle), and
limit violations of the ACC's own request while it is in command (above 2.0 m/s², below its
deceleration floor, a rate above its jerk limit, or accelerating above the set speed + the
reference margin), which law of the ACC was active when the driver pressed (``following`` /
``cruise``), and what the ACC made of the reference (accepted / clipped / refused and why).

Examples
--------
>>> import numpy as np
>>> table = ReferenceTable(np.ones((3, 5)), np.array([4.0, 5.0, 6.0]))
>>> P, D = table({"episode": np.array([2, 0])})
>>> P.shape, D.tolist()
((2, 5), [6.0, 4.0])
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.neighbors import KNeighborsRegressor
from sklearn.preprocessing import StandardScaler

from copacc.data.profiles import descriptors, resample_profile
from copacc.data.twin.acc import ISO_ACCEL_MAX_MPS2, REF_STATUS

__all__ = ["ClosedLoopConfig", "ReferenceTable", "DurationModel", "episode_metrics", "summarise", "CLOSED_LOOP_METRICS"]

_log = logging.getLogger(__name__)
_TOL = 1e-6
#: the summary metrics of one controller, ``closed_loop/<controller>/<metric>``
CLOSED_LOOP_METRICS = ("override_rate", "pass_time_s", "max_jerk_mps3", "min_time_headway_s", "min_ttc_s",
                       "collisions", "limit_violations", "references_clipped", "references_refused",
                       "incomplete", "n_overtakes")


@dataclass
class ClosedLoopConfig:
    """Settings of ``copacc.cli.closed_loop`` (``conf/closed_loop/default.yaml``)."""

    baselines: list[str] = field(default_factory=lambda: ["mlp"])   #: end-to-end models driving the ACC besides ``model``
    trip: str | None = None      #: the twin trip re-run (default: the first shared-control trip)
    n_folds: int = 3             #: cross-fitting: each overtake is driven by a model fitted without its event
    assist_time_gap_s: float | None = 0.8   #: also run every controller with the overtaking assist at this time gap (null: not)
    duration_neighbours: int = 7  #: k of the duration model
    n_boot: int = 1000
    level: float = 0.95

    def __post_init__(self) -> None:
        if int(self.n_folds) < 2:
            raise ValueError(f"closed_loop.n_folds = {self.n_folds!r} is invalid: expected >= 2 (cross-fitting; "
                             "a model never drives an overtake whose event it was fitted on)")
        if self.assist_time_gap_s is not None and not 0.5 <= float(self.assist_time_gap_s) <= 4.0:
            raise ValueError(f"closed_loop.assist_time_gap_s = {self.assist_time_gap_s!r} is invalid: expected "
                             "null or 0.5-4 s (ISO 15622 allows down to 0.8 s)")
        if int(self.duration_neighbours) < 1:
            raise ValueError(f"closed_loop.duration_neighbours = {self.duration_neighbours!r} is invalid: expected >= 1")


class ReferenceTable:
    """An :class:`~copacc.data.twin.acc.AccReferencePolicy` that hands out precomputed references.

    Row ``c`` of ``profiles`` ``(n, L)`` and ``durations`` ``(n,)`` is the reference of batch column ``c``.
    """

    def __init__(self, profiles: np.ndarray, durations: np.ndarray) -> None:
        self.profiles = profiles
        self.durations = durations

    def __call__(self, context: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        idx = np.asarray(context["episode"], int)
        return self.profiles[idx], self.durations[idx]


class DurationModel(RegressorMixin, BaseEstimator):
    """The duration of the passing phase (s) from the context: k nearest neighbours on standardised
    features, the geometric mean of their durations. The profile predictors give a shape over
    normalised time; the ACC needs it in seconds.

    Examples
    --------
    >>> import numpy as np
    >>> m = DurationModel(n_neighbors=1).fit(np.array([[0.0], [10.0]]), np.array([5.0, 20.0]))
    >>> m.predict(np.array([[1.0], [9.0]])).round(6).tolist()
    [5.0, 20.0]
    """

    def __init__(self, n_neighbors: int = 7) -> None:
        self.n_neighbors = n_neighbors

    def fit(self, X: np.ndarray, y: np.ndarray) -> DurationModel:
        X, y = np.asarray(X, float), np.asarray(y, float)
        self.scaler_ = StandardScaler().fit(X)
        self.knn_ = KNeighborsRegressor(n_neighbors=min(int(self.n_neighbors), len(X))).fit(
            np.nan_to_num(self.scaler_.transform(X)), np.log(y))
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.exp(self.knn_.predict(np.nan_to_num(self.scaler_.transform(np.asarray(X, float)))))


def _min_or_nan(x: np.ndarray) -> float:
    return float(np.min(x)) if len(x) else float("nan")


def episode_metrics(res: object, cols: np.ndarray, margin_mps: float) -> pd.DataFrame:
    """One row per batch column in ``cols`` of a :class:`~copacc.data.twin.simulate.BatchResult`."""
    acc = res.cfg.acc
    dt = res.dt_s
    rows = []
    status = res.reference_status if res.reference_status is not None else np.zeros(res.enc.n, np.int8)
    reasons = res.reference_reasons if res.reference_reasons is not None else np.full(res.enc.n, "", object)
    for c in np.asarray(cols, int):
        st = res.episode_state(int(c))
        n = len(st["speed"])
        k0 = int(round(res.t0_s[c] / dt)) if np.isfinite(res.t0_s[c]) else n
        done = bool(res.complete[c])
        t = np.arange(n) * dt
        if done:
            prof = resample_profile(t, st["accel_long"].astype(float), res.t0_s[c], res.t_end_s[c], L=100)
            jerk = descriptors(prof, float(res.t_end_s[c] - res.t0_s[c]))["max_jerk"]
        else:
            jerk = float("nan")
        sl = slice(k0, n)
        v = st["speed"][sl].astype(float)
        valid = (st["target_valid"][sl] > 0.5) & (v > 1.0)
        gap = st["target_distance"][sl].astype(float)
        rel = st["target_rel_speed"][sl].astype(float)
        closing = valid & (rel < -0.1)
        req = st["acc_accel_request"].astype(float)
        commanded = st["acc_state"] < 3.5            # 2 cruise / 3 following: the ACC, not the driver's pedal
        rate = np.abs(np.diff(req)) / dt
        over = commanded & (st["speed"] > st["acc_set_speed"] + margin_mps + 0.5) & (req > 0.05)
        viol = int(np.sum(commanded & (req > ISO_ACCEL_MAX_MPS2 + _TOL)) + np.sum(commanded & (req < acc.decel_min_mps2 - _TOL))
                   + np.sum(rate > acc.jerk_max_mps3 + 1e-3) + np.sum(over))
        clear = np.concatenate([st["lead_clearance"], st["lane1_clearance"]]).astype(float)
        kp = int(round((res.t0_s[c] + res.override_start_s[c]) / dt)) if np.isfinite(res.override_start_s[c]) else -1
        press = "" if not 0 <= kp < n else ("following" if st["acc_state"][kp] == 3 else "cruise")
        rows.append({
            "column": int(c), "complete": done, "overridden": bool(res.overridden[c]),
            "pass_time_s": float(res.t_end_s[c] - res.t0_s[c]) if done else float("nan"),
            "max_jerk_mps3": jerk,
            "min_time_headway_s": _min_or_nan(gap[valid] / v[valid]),
            "min_ttc_s": _min_or_nan(gap[closing] / -rel[closing]),
            "collision": bool(np.any(clear[np.isfinite(clear)] <= 0.0)),
            "limit_violation_steps": viol,
            "press_acc_law": press if res.overridden[c] else "",
            "reference": REF_STATUS[int(status[c])], "reference_reason": str(reasons[c]),
        })
    return pd.DataFrame(rows)


def _boot(x: np.ndarray, rng: np.random.Generator, n_boot: int, level: float) -> tuple[float, float]:
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return float("nan"), float("nan")
    means = rng.choice(x, (n_boot, len(x))).mean(axis=1)
    a = (1 - level) / 2
    return float(np.quantile(means, a)), float(np.quantile(means, 1 - a))


def summarise(per: pd.DataFrame, controller: str, n_boot: int = 1000, level: float = 0.95,
              seed: int = 0) -> dict[str, float]:
    """The controller's ``closed_loop/<controller>/<metric>`` (means over overtakes, minima where named
    ``min_*``, counts of collisions / violations / references) with bootstrap intervals ``_lo`` / ``_hi``."""
    rng = np.random.default_rng(seed)
    p = f"closed_loop/{controller}/"
    out = {p + "n_overtakes": float(len(per)), p + "incomplete": float((~per["complete"]).sum()),
           p + "override_rate": float(per["overridden"].mean()),
           p + "pass_time_s": float(per["pass_time_s"].mean()),
           p + "max_jerk_mps3": float(per["max_jerk_mps3"].mean()),
           p + "min_time_headway_s": float(per["min_time_headway_s"].min()),
           p + "min_ttc_s": float(per["min_ttc_s"].min()),
           p + "median_min_time_headway_s": float(per["min_time_headway_s"].median()),
           p + "collisions": float(per["collision"].sum()),
           p + "limit_violations": float((per["limit_violation_steps"] > 0).sum()),
           p + "references_clipped": float((per["reference"] == "clipped").sum()),
           p + "references_refused": float((per["reference"] == "refused").sum()),
           p + "presses_while_following": float((per["press_acc_law"] == "following").sum() / max(1, per["overridden"].sum()))}
    for m, col in (("override_rate", "overridden"), ("pass_time_s", "pass_time_s"), ("max_jerk_mps3", "max_jerk_mps3")):
        out[p + m + "_lo"], out[p + m + "_hi"] = _boot(per[col].to_numpy(float), rng, n_boot, level)
    return out
