"""Sampling of overtaking encounters: road section, lead vehicle, passing-lane traffic, per-event driver state.

An *encounter* starts with the ego cruising in the right lane (lane 0) at its desired (or set)
speed and a slower lead vehicle ahead, far enough that the approach lasts
``traffic.approach_time_s`` before the driver would want to pass. Each encounter lies on a road
section with its own posted limit (``traffic.speed_limits_kmh``: urban motorway to autoroute); the
desired speed and the ACC set speed follow it. In ``driver.follow_share`` of the encounters the
driver first follows the lead for ``driver.follow_duration_s`` (the ACC or the driver settles at
its time gap) before wanting to pass. The lead varies its speed in accelerate/brake episodes and
may be the last vehicle of a platoon; with probability ``traffic.passing_traffic_prob`` a faster
vehicle comes up in the passing lane and can make the driver wait behind the lead.

Every draw is made in a fixed order from the encounter stream (seed, driver, trip), so a parameter
that only scales a draw (``driver.intent_latent_sd``) changes nothing else.

Examples
--------
>>> import numpy as np
>>> from copacc.data.twin.config import TwinConfig
>>> from copacc.data.twin.scenario import sample_encounters
>>> cfg = TwinConfig()
>>> enc = sample_encounters(np.array([0, 1, 2]), cfg, cfg.driver, np.random.default_rng(0))
>>> bool(np.all(enc.lead_speed_mps < enc.v_des_mps))
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from copacc.data.twin.config import DriverConfig, TrafficConfig, TwinConfig

__all__ = ["Encounters", "sample_encounters", "concat_encounters", "lognormal_mean_sd", "TRIP_CODES",
           "SIGNAL_BEFORE", "SIGNAL_AFTER", "SIGNAL_NONE"]

KMH = 1.0 / 3.6
#: Integer code of each trip type inside the simulator.
TRIP_CODES: dict[str, int] = {"forced_acc": 0, "manual": 1, "shared": 2}
#: Turn-signal patterns of a lane change: on before the lateral motion, only after it started, never.
SIGNAL_BEFORE, SIGNAL_AFTER, SIGNAL_NONE = 0, 1, 2
_MIN_LEAD_TARGET_MPS = 12.0


@dataclass
class Encounters:
    """Initial conditions and per-event random draws; every field has shape ``(n,)`` or ``(n, M)``."""

    trip_code: np.ndarray
    speed_limit_mps: np.ndarray
    v_des_mps: np.ndarray
    v_set_mps: np.ndarray
    v0_mps: np.ndarray
    gap0_m: np.ndarray
    lead_is_truck: np.ndarray
    lead_platoon_n: np.ndarray          #: vehicles in the lead's platoon (1: a single lead)
    lead_length_m: np.ndarray           #: rear of the lead to the front of its platoon's first vehicle
    lead_speed_mps: np.ndarray          #: the lead's mean speed
    lead_ep_t_s: np.ndarray             #: (n, M) start times of the lead's speed episodes
    lead_ep_dv_mps: np.ndarray          #: (n, M) target speed of each episode, relative to the mean
    lead_ep_accel_mps2: np.ndarray      #: (n, M) acceleration magnitude of each episode
    lane1_present: np.ndarray
    lane1_x0_m: np.ndarray
    lane1_speed_mps: np.ndarray
    lane1_platoon_m: np.ndarray
    grade_rad: np.ndarray
    trigger_thw_s: np.ndarray
    trigger_ttc_s: np.ndarray
    check_delay_s: np.ndarray
    anticipates: np.ndarray
    hesitates: np.ndarray
    follow_until_s: np.ndarray          #: no wish to pass before this episode time (0: no follow stretch)
    follow_thw_s: np.ndarray            #: manual car-following time gap of this encounter
    lane_change_s: np.ndarray
    return_change_s: np.ndarray
    signal_out_mode: np.ndarray         #: SIGNAL_BEFORE / SIGNAL_AFTER / SIGNAL_NONE, change out
    signal_out_s: np.ndarray            #: lead before t0 (before) or delay after t0 (after), s
    signal_ret_mode: np.ndarray         #: the same for the return
    signal_ret_s: np.ndarray
    override_reaction_s: np.ndarray
    release_reaction_s: np.ndarray
    intent_eps: np.ndarray
    intent_latent: np.ndarray           #: latent urgency (already scaled by intent_latent_sd)
    z_amp: np.ndarray
    z_tp: np.ndarray
    steer_style: np.ndarray
    pedal_style: np.ndarray
    z_style: np.ndarray

    @property
    def n(self) -> int:
        return len(self.trip_code)

    def subset(self, idx: np.ndarray | slice) -> Encounters:
        """The encounters at ``idx``."""
        return Encounters(**{f.name: getattr(self, f.name)[idx] for f in fields(self)})


def concat_encounters(parts: list[Encounters]) -> Encounters:
    """Concatenate encounter sets (e.g. of several drivers and trips) into one batch."""
    return Encounters(**{f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(Encounters)})


def lognormal_mean_sd(rng: np.random.Generator, mean: float, sd: float, n: int) -> np.ndarray:
    """``n`` log-normal draws with the given mean and standard deviation (not log-space parameters)."""
    s2 = math.log(1.0 + (sd / mean) ** 2)
    return rng.lognormal(math.log(mean) - s2 / 2.0, math.sqrt(s2), n)


def _lane_change_durations(rng: np.random.Generator, n: int, d: DriverConfig) -> np.ndarray:
    return np.clip(lognormal_mean_sd(rng, d.lane_change_mean_s, d.lane_change_sd_s, n),
                   d.lane_change_min_s, d.lane_change_max_s)


def _truncated_uniform(rng: np.random.Generator, lo: np.ndarray, hi: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """Uniform on [lo, hi] shrunk below ``cap``: the range keeps at least half its width (no point mass)."""
    hi2 = np.minimum(hi, cap)
    lo2 = np.minimum(lo, hi2 - 0.5 * (hi - lo))
    return lo2 + rng.random(len(lo)) * (hi2 - lo2)


def _signals(rng: np.random.Generator, n: int, d: DriverConfig) -> tuple[np.ndarray, np.ndarray]:
    """Turn-signal pattern and timing of ``n`` lane changes."""
    u = rng.random(n)
    mode = np.where(u < d.signal_after_prob, SIGNAL_AFTER,
                    np.where(u < d.signal_after_prob + d.signal_none_prob, SIGNAL_NONE, SIGNAL_BEFORE))
    lead = np.clip(d.signal_lead_s * np.exp(d.signal_lead_logsd * rng.normal(0.0, 1.0, n)), 0.2, 6.0)
    after = rng.uniform(*d.signal_after_delay_s, n)
    return mode, np.where(mode == SIGNAL_AFTER, after, lead)


def _lead_episodes(rng: np.random.Generator, tr: TrafficConfig, max_episode_s: float, v_lead: np.ndarray,
                   is_truck: np.ndarray) -> tuple[np.ndarray, ...]:
    """The lead's speed episodes (Poisson arrivals: times, speed changes, accelerations, each (n, M)) and
    its platoon (vehicles, length in m, each (n,)), drawn in this order from ``rng``."""
    n = len(v_lead)
    M = int(math.ceil(max_episode_s / 60.0 * tr.lead_episode_rate_per_min * 1.5)) + 4
    if tr.lead_episode_rate_per_min > 0:
        gaps = rng.exponential(60.0 / tr.lead_episode_rate_per_min, (n, M))
    else:
        gaps = np.full((n, M), 1e9)
    ep_t = np.cumsum(gaps, axis=1)
    ep_dv = rng.uniform(*tr.lead_episode_speed_change_mps, (n, M))
    ep_dv = np.maximum(v_lead[:, None] + ep_dv, _MIN_LEAD_TARGET_MPS) - v_lead[:, None]
    ep_acc = rng.uniform(*tr.lead_episode_accel_mps2, (n, M))
    in_platoon = rng.random(n) < tr.lead_platoon_prob
    n_plat = np.where(in_platoon, rng.integers(tr.lead_platoon_size[0], tr.lead_platoon_size[1] + 1, n), 1)
    veh_len = np.where(is_truck, tr.truck_length_m, tr.car_length_m)
    lead_len = n_plat * veh_len + (n_plat - 1) * tr.lead_platoon_gap_s * v_lead
    return ep_t, ep_dv, ep_acc, n_plat, lead_len


def sample_encounters(trip_code: np.ndarray, cfg: TwinConfig, d: DriverConfig,
                      rng: np.random.Generator) -> Encounters:
    """Draw ``len(trip_code)`` encounters for driver ``d``; draws are made in a fixed order."""
    n = len(trip_code)
    tr = cfg.traffic
    section = rng.choice(len(tr.speed_limits_kmh), size=n, p=np.asarray(tr.speed_limit_probs, float))
    limit_kmh = np.asarray(tr.speed_limits_kmh, float)[section]
    limit = limit_kmh * KMH
    v_des = limit + d.desired_speed_offset_kmh * KMH
    v_set = np.round(v_des / KMH + cfg.acc.set_speed_offset_kmh) * KMH   # integer km/h on the HMI
    is_truck = rng.random(n) < tr.truck_fraction
    cap = v_des - tr.min_speed_deficit_kmh * KMH
    lo = np.where(is_truck, tr.truck_speed_kmh[0] * KMH, tr.car_speed_frac[0] * limit)
    hi = np.where(is_truck, tr.truck_speed_kmh[1] * KMH, tr.car_speed_frac[1] * limit)
    v_lead = _truncated_uniform(rng, lo, hi, cap)
    acc_trip = trip_code != TRIP_CODES["manual"]
    v0 = np.where(acc_trip, v_set, v_des) + rng.normal(0.0, 0.3, n)
    trig_thw = d.trigger_time_gap_s * np.exp(rng.normal(0.0, d.trigger_spread, n))
    trig_ttc = d.trigger_ttc_s * np.exp(rng.normal(0.0, d.trigger_spread, n))
    closing = np.maximum(v0 - v_lead, 0.5)
    approach = rng.uniform(*tr.approach_time_s, n)
    gap0 = v0 * trig_thw + closing * trig_ttc + closing * (approach + cfg.sim.warmup_s)
    gap0 = np.clip(gap0, 40.0, 600.0)
    # a following stretch: the encounter starts with the ego already behind the lead, near its time gap
    follows = rng.random(n) < d.follow_share
    follow_s = rng.uniform(*d.follow_duration_s, n)
    follow_thw = np.clip(d.follow_time_gap_s * np.exp(d.follow_time_gap_logsd * rng.normal(0.0, 1.0, n)), 0.6, 3.5)
    settle = rng.uniform(1.0, 1.4, n)
    gap_follow = np.where(acc_trip, cfg.acc.standstill_gap_m + cfg.acc.time_gap_s * v_lead,
                          d.idm_standstill_gap_m + follow_thw * v_lead) * settle
    v0 = np.where(follows, v_lead + 0.2 * rng.normal(0.0, 1.0, n), v0)
    gap0 = np.where(follows, gap_follow, gap0)
    follow_until = np.where(follows, cfg.sim.warmup_s + follow_s, 0.0)
    t_trig = np.where(follows, follow_until, approach + cfg.sim.warmup_s)
    lane1 = rng.random(n) < tr.passing_traffic_prob
    lane1_v = v0 + rng.uniform(*tr.passing_traffic_rel_speed_kmh, n) * KMH
    # the passing-lane vehicle starts behind the ego, placed so that it arrives around the trigger
    lane1_x0 = rng.uniform(*tr.passing_traffic_start_m, n) - (lane1_v - v0) * t_trig * rng.uniform(0.6, 1.0, n)
    platoon = rng.uniform(*tr.passing_traffic_platoon_m, n)
    grade = np.arctan(rng.normal(0.0, tr.grade_sd_percent / 100.0, n))
    check = d.check_delay_s * np.exp(rng.normal(0.0, 0.3, n))
    lc = _lane_change_durations(rng, n, d)
    rc = _lane_change_durations(rng, n, d)
    eps = rng.normal(0.0, d.intent_noise, n) if d.intent_noise > 0 else np.zeros(n)
    z_amp = rng.normal(0.0, 1.0, n)
    z_tp = rng.normal(0.0, 1.0, n)
    z_style = rng.normal(0.0, 1.0, n)
    z2 = rng.normal(0.0, 1.0, (2, n))
    anticipates = rng.random(n) < d.anticipation_prob
    hesitates = rng.random(n) < d.hesitation_prob
    ep_t, ep_dv, ep_acc, n_plat, lead_len = _lead_episodes(rng, tr, cfg.sim.max_episode_s, v_lead, is_truck)
    # --- human signals and reaction times, latent intent
    s_out_mode, s_out = _signals(rng, n, d)
    s_ret_mode, s_ret = _signals(rng, n, d)
    react = d.override_reaction_s * np.exp(d.reaction_logsd * rng.normal(0.0, 1.0, n))
    release = d.release_reaction_s * np.exp(d.reaction_logsd * rng.normal(0.0, 1.0, n))
    latent = d.intent_latent_sd * rng.normal(0.0, 1.0, n)
    return Encounters(
        trip_code=np.asarray(trip_code), speed_limit_mps=limit, v_des_mps=v_des, v_set_mps=v_set,
        v0_mps=v0, gap0_m=gap0, lead_is_truck=is_truck, lead_platoon_n=n_plat, lead_length_m=lead_len,
        lead_speed_mps=v_lead, lead_ep_t_s=ep_t, lead_ep_dv_mps=ep_dv, lead_ep_accel_mps2=ep_acc,
        lane1_present=lane1, lane1_x0_m=lane1_x0, lane1_speed_mps=lane1_v, lane1_platoon_m=platoon, grade_rad=grade,
        trigger_thw_s=trig_thw, trigger_ttc_s=trig_ttc, check_delay_s=check, anticipates=anticipates,
        hesitates=hesitates, follow_until_s=follow_until, follow_thw_s=follow_thw, lane_change_s=lc,
        return_change_s=rc, signal_out_mode=s_out_mode, signal_out_s=s_out, signal_ret_mode=s_ret_mode,
        signal_ret_s=s_ret, override_reaction_s=react, release_reaction_s=release, intent_eps=eps,
        intent_latent=latent, z_amp=z_amp, z_tp=z_tp, steer_style=z2[0], pedal_style=z2[1], z_style=z_style,
    )
