"""Assembling simulated encounters into trips: a continuous 100 Hz timeline and its event table.

A trip is ``[cruise][encounter 1][cruise][encounter 2] ... [cruise]``. Encounters come from the
simulator; the cruising stretches between them are not simulated traffic but a smooth speed blend
(cosine, at most ``0.3 m/s^2``) from the end speed of one encounter to the start speed of the next,
in the right lane, on the next encounter's road section (speed limit, set speed). A stretch may
hold a non-overtake manoeuvre (:mod:`copacc.data.twin.manoeuvres`). Finally the road's curvature
is laid over the whole trip (:mod:`copacc.data.twin.road`). Only the encounters carry events.

Random streams: the manoeuvre of the stretch before encounter ``j`` draws from
``(seed, driver, trip, 5, j)``, the road from ``(seed, driver, trip, 4)``, the map from
``(seed, driver, trip, 6)``.

Examples
--------
>>> import numpy as np
>>> from copacc.data.twin.trip import cruise_blend
>>> v, a = cruise_blend(30.0, 32.0, n=501, dt=0.01)
>>> round(float(v[0]), 2), round(float(v[-1]), 2), round(float(a.max()), 3)
(30.0, 32.0, 0.628)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from copacc.data.twin.config import INTENTS, TwinConfig
from copacc.data.twin.manoeuvres import Manoeuvre, manoeuvre_channels, sample_manoeuvre
from copacc.data.twin.road import apply_curvature, curvature_profile, map_curvature
from copacc.data.twin.simulate import STATE_CHANNELS, BatchResult
from copacc.data.twin.vehicle import pedal_position

__all__ = ["TripTimeline", "cruise_blend", "assemble_trip", "TRIP_STATE_CHANNELS"]

#: Channels of a trip's noise-free state (the simulator's, the road's, the speed limit and event id).
TRIP_STATE_CHANNELS: tuple[str, ...] = STATE_CHANNELS + ("speed_limit", "event", "road_curvature",
                                                         "map_curvature", "distance")


@dataclass
class TripTimeline:
    """One trip's noise-free 100 Hz state, its events and its non-overtake manoeuvres.

    Attributes
    ----------
    trip_id : str
        ``<driver>_<trip name>``, also the stem of the trip's log files.
    t_s : ndarray, shape (K,)
        Time since the start of the log, s.
    state : dict[str, ndarray]
        Each of :data:`TRIP_STATE_CHANNELS`, shape (K,), float32.
    events : pandas.DataFrame
        One row per encounter with its ground truth (trip-relative times).
    manoeuvres : pandas.DataFrame
        One row per non-overtake manoeuvre: trip, kind, t_start_s, t_back_s, t_end_s, shift_m, has_target.
    """

    trip_id: str
    t_s: np.ndarray
    state: dict[str, np.ndarray]
    events: pd.DataFrame
    manoeuvres: pd.DataFrame


def cruise_blend(v_from: float, v_to: float, n: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Cosine speed blend over ``n`` samples: speed (m/s) and its derivative (m/s²)."""
    T = (n - 1) * dt
    tt = np.arange(n) * dt
    v = v_from + (v_to - v_from) * 0.5 * (1 - np.cos(np.pi * tt / T))
    a = (v_to - v_from) * 0.5 * np.pi / T * np.sin(np.pi * tt / T)
    return v, a


def _cruise_segment(cfg: TwinConfig, v_from: float, v_to: float, trip_type: str, v_set: float,
                    speed_limit: float, man: Manoeuvre | None) -> dict[str, np.ndarray]:
    dt = cfg.sim.dt_s
    dur = max(cfg.logger.transition_s, abs(v_to - v_from) / 0.3 * np.pi / 2, man.duration_s if man else 0.0)
    n = int(round(dur / dt)) + 1
    v, a = cruise_blend(v_from, v_to, n, dt)
    acc = trip_type != "manual"
    nan = np.full(n, np.nan)
    z = np.zeros(n)
    seg = {ch: z for ch in TRIP_STATE_CHANNELS}
    seg.update({
        "speed": v, "accel_long": a, "accel_imu": a,
        "throttle": z if acc else pedal_position(a, v, cfg.vehicle),
        "acc_accel_request": a if acc else z,
        "acc_state": np.full(n, 2.0 if acc else 0.0),
        "acc_set_speed": np.full(n, v_set if acc else 0.0),
        "target_distance": nan, "target_rel_speed": nan, "target_accel": nan,
        "lead_clearance": nan, "lane1_clearance": nan, "lead_gap": nan, "desired_accel": nan,
        "phase": np.full(n, -1.0), "speed_limit": np.full(n, speed_limit), "event": np.full(n, -1.0),
    })
    if man is not None:
        ch = manoeuvre_channels(man, np.arange(n) * dt, cfg)
        W = cfg.traffic.lane_width_m
        y = ch["lateral_position"]
        lane = np.clip(np.floor((y + W / 2) / W), 0, 2)
        vv = np.maximum(v, 1.0)
        seg.update(ch)
        seg.update({"lane_id": lane, "lane_offset": y - lane * W, "yaw_rate": ch["accel_lat"] / vv})
    return {k: np.asarray(val, np.float32) for k, val in seg.items()}


def _event_row(trip_id: str, driver_id: str, trip_type: str, j: int, res: BatchResult, col: int,
               ep: dict[str, np.ndarray], off_s: float, profile_points: int, dt: float) -> dict[str, object]:
    t0, te = float(res.t0_s[col]), float(res.t_end_s[col])
    k0, k1 = int(round(t0 / dt)), int(round(te / dt))
    a_act = ep["accel_long"][k0:k1 + 1].astype(float)
    tau = np.linspace(0.0, 1.0, profile_points)
    raw = ep["desired_accel"][k0:k1 + 1].astype(float)
    ok = np.isfinite(raw)            # the wish is recorded while passing: at t_end itself it is not
    if ok.any() and not ok.all():
        raw = np.interp(np.arange(len(raw)), np.flatnonzero(ok), raw[ok])
    des = np.interp(tau, np.linspace(0.0, 1.0, k1 - k0 + 1), raw)
    mode = {"forced_acc": "forced_acc", "manual": "manual"}.get(
        trip_type, "override" if res.overridden[col] else "accepted_acc")
    return {
        "trip": trip_id, "driver": driver_id, "trip_type": trip_type, "event": j + 1, "mode": mode,
        "t0_s": round(off_s + t0, 6), "t_end_s": round(off_s + te, 6), "duration_s": round(te - t0, 6),
        "t_signal_s": round(off_s + float(res.t_signal_s[col]), 6),
        "t_signal_return_s": round(off_s + float(res.t_signal_return_s[col]), 6),
        "lane_change_s": float(res.lane_change_s[col]),
        "return_change_s": float(res.enc.return_change_s[col]),
        "speed_limit_mps": float(res.enc.speed_limit_mps[col]),
        "followed": bool(res.enc.follow_until_s[col] > 0),
        "lead_platoon_n": int(res.enc.lead_platoon_n[col]),
        "intent": INTENTS[int(res.intent[col])], "urgency": float(res.urgency[col]),
        "context_urgency": float(res.context_urgency[col]),
        "latent_urgency": float(res.enc.intent_latent[col]),
        "amplitude_mps2": float(res.amplitude_mps2[col]), "peak_time_s": float(res.peak_time_s[col]),
        "would_override": bool(res.would_override[col]), "overridden": bool(res.overridden[col]),
        "override_start_s": float(res.override_start_s[col]),
        "override_end_s": float(res.override_end_s[col]),
        "blocked_s": float(res.blocked_s[col]),
        "speed_t0_mps": float(res.speed_t0_mps[col]), "gap_t0_m": float(res.gap_t0_m[col]),
        "peak_accel_mps2": float(a_act.max()), "mean_accel_mps2": float(a_act.mean()),
        "desired_profile": des.astype(np.float64),
    }


def assemble_trip(trip_id: str, driver_id: str, trip_type: str, results: list[tuple[BatchResult, int]],
                  cfg: TwinConfig, profile_points: int, stream: tuple[int, int, int]) -> TripTimeline:
    """Place encounters one after another, with cruising stretches between them, on a curved road.

    Parameters
    ----------
    trip_id, driver_id, trip_type : str
        Identity of the trip.
    results : list of (BatchResult, column)
        The encounters in trip order: the batch that simulated each one and its column in it.
    cfg : TwinConfig
        Twin parameters.
    profile_points : int
        Length L of the desired-profile ground truth.
    stream : (seed, driver index, trip index)
        Keys of the trip's random streams (manoeuvres, road, map).
    """
    dt = cfg.sim.dt_s
    seed, d_idx, t_idx = stream
    segs: list[dict[str, np.ndarray]] = []
    rows, mans = [], []
    k_off = 0
    v_prev = None
    acc = trip_type != "manual"
    for j, (res, col) in enumerate(results):
        n_k = int(res.n_steps[col])
        ep = res.episode_state(col)
        v_start = float(ep["speed"][0])
        limit = float(res.enc.speed_limit_mps[col])
        v_set = float(res.enc.v_set_mps[col])
        man = sample_manoeuvre(cfg, np.random.default_rng([seed, d_idx, t_idx, 5, j])) if j > 0 else None
        seg = _cruise_segment(cfg, v_start if v_prev is None else v_prev, v_start, trip_type, v_set, limit, man)
        if man is not None:
            t_m = k_off * dt
            mans.append({"trip": trip_id, "kind": man.kind, "t_start_s": round(t_m + man.start_s, 6),
                         "t_back_s": round(t_m + man.back_s, 6),
                         "t_end_s": round(t_m + man.back_s + man.second_s, 6), "shift_m": man.shift_m,
                         "has_target": bool(np.isfinite(man.target_gap_m))})
        segs.append(seg)
        k_off += len(seg["speed"])
        ep["speed_limit"] = np.full(n_k, limit, np.float32)
        ep["event"] = np.full(n_k, j + 1, np.float32)
        segs.append(ep)
        rows.append(_event_row(trip_id, driver_id, trip_type, j, res, col, ep, k_off * dt, profile_points, dt))
        k_off += n_k
        v_prev = float(ep["speed"][-1])
        last = (v_set if acc else 0.0, limit)
    seg = _cruise_segment(cfg, v_prev, v_prev, trip_type, last[0], last[1], None)
    segs.append(seg)
    nan_ok = {"road_curvature", "map_curvature", "distance"}
    state = {ch: np.concatenate([s[ch] if ch in s else np.zeros(len(s["speed"]), np.float32) for s in segs])
             .astype(np.float32) for ch in TRIP_STATE_CHANNELS if ch not in nan_ok}
    K = len(state["speed"])
    s_m, kappa = curvature_profile(float(np.sum(state["speed"], dtype=float) * dt) + 1000.0, cfg.road,
                                   np.random.default_rng([seed, d_idx, t_idx, 4]))
    apply_curvature(state, dt, s_m, kappa, cfg.vehicle)
    state["map_curvature"] = map_curvature(state["distance"].astype(float), s_m, kappa, cfg.road,
                                           np.random.default_rng([seed, d_idx, t_idx, 6])).astype(np.float32)
    man_df = pd.DataFrame(mans, columns=["trip", "kind", "t_start_s", "t_back_s", "t_end_s", "shift_m", "has_target"])
    return TripTimeline(trip_id=trip_id, t_s=np.arange(K) * dt, state=state, events=pd.DataFrame(rows),
                        manoeuvres=man_df)
