"""The vectorised encounter simulator: one step loop over time, NumPy arrays over episodes.

Each episode is one overtaking encounter (see :mod:`copacc.data.twin.scenario`). The driver goes
through the phases

    0 approach (and, in ``driver.follow_share`` of the encounters, a long car-following stretch)
    -> 1 wants to pass (mirror check, waits for a gap in the passing lane)
    -> 2 turn signal -> 3 active passing phase, from t0 (lateral motion starts) to t_end
    (ego rear ahead of the lead's front by ``return_margin_m``) -> 4 return lane change
    -> 5 settle (``post_s``, and until any override is released) -> 6 finished.

Longitudinal control depends on the trip type: the ACC (forced-ACC and shared trips) or the
driver (manual trips: IIDM car following and the desired profile while passing). The driver works
the accelerator pedal, rate limited (``pedal_apply_rate_pct_s``, ``pedal_release_rate_pct_s``), and
the brake (jerk limited) below coasting. In shared trips the driver presses the throttle when the
ACC's request falls short of the desired acceleration by more than ``override_tolerance_mps2`` for
a log-normal reaction time; the car then follows the larger of the ACC's request and the pedal's
demand (ISO 15622 override). The driver releases once wanting no more than the ACC gives, for a
log-normal reaction time: during the pass or after it, not at t_end by construction. In forced-ACC
trips the press rule is only evaluated (``would_override``), never acted on.

Examples
--------
>>> import numpy as np
>>> from copacc.data.twin.config import TwinConfig
>>> from copacc.data.twin.scenario import sample_encounters
>>> from copacc.data.twin.simulate import simulate_batch
>>> cfg = TwinConfig()
>>> enc = sample_encounters(np.array([1, 2]), cfg, cfg.driver, np.random.default_rng(1))
>>> res = simulate_batch(enc, cfg, cfg.driver, seeds=np.array([10, 11]))
>>> bool(np.all(res.complete)), bool(np.all(res.t_end_s > res.t0_s))
(True, True)
"""

from __future__ import annotations

import dataclasses
import logging
from dataclasses import dataclass

import numpy as np

from copacc.data.twin.acc import Acc, AccReferencePolicy
from copacc.data.twin.config import DriverConfig, TwinConfig
from copacc.data.twin.driver import (
    DriverParams,
    choose_intent,
    desired_accel,
    idm_accel,
    profile_parameters,
    profile_sustain,
    urgency,
)
from copacc.data.twin.scenario import SIGNAL_AFTER, SIGNAL_BEFORE, TRIP_CODES, Encounters
from copacc.data.twin.stages import integrate, lateral_position, lead_step, perceive, platoon_step, record
from copacc.data.twin.state import STATE_CHANNELS, VEHICLE_WIDTH_M, derive_state
from copacc.data.twin.vehicle import Powertrain, drag_accel, traction_limit

__all__ = ["BatchResult", "simulate_batch", "STATE_CHANNELS", "PHASES"]

_log = logging.getLogger(__name__)
KMH = 1.0 / 3.6
PHASES = ("approach", "want", "signal", "passing", "return", "settle", "finished")
_LOOP_CHANNELS: tuple[str, ...] = (
    "speed", "accel_long", "throttle", "brake", "acc_accel_request", "acc_mode", "target_valid",
    "target_distance", "target_rel_speed", "target_accel", "lateral_position", "lead_gap", "lane1_gap",
    "desired_accel", "phase",
)
_NEVER = 1e9  # sentinel time of an event that has not happened (avoids NaN checks in the loop)
#: step the batch with the compiled loop (:mod:`copacc.data.twin.kernel`) when no ACC reference is asked
#: for; ``False`` runs the NumPy loop below, the reference implementation (the kernel's tests switch it)
USE_KERNEL = True
_COAST_BRAKE_MPS2 = 0.3   # a human brakes when wanting this much less than coasting gives
_RELAX_S = 2.0            # after the pass, the wish to accelerate fades with this time constant
_LC_PER_THW = 4.0         # lane change out at most this many times the time headway at t0 (modelling choice)


@dataclass
class BatchResult:
    """Output of :func:`simulate_batch`.

    :meth:`episode_state` gives one episode's noise-free state (each of :data:`STATE_CHANNELS`,
    shape ``(n_steps[i],)``, float32); :attr:`state` the whole batch, shape ``(T, n)`` (steps past an
    episode's end keep being simulated but carry no event). Per-episode fields have shape ``(n,)``;
    times are episode-relative, s.
    """

    dt_s: float
    rec: dict[str, np.ndarray]
    enc: Encounters
    cfg: TwinConfig
    wander: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    n_steps: np.ndarray
    complete: np.ndarray
    t0_s: np.ndarray
    t_end_s: np.ndarray
    t_signal_s: np.ndarray          #: left signal on (NaN: the change out was not signalled)
    t_signal_return_s: np.ndarray   #: right signal on (NaN: the return was not signalled)
    lane_change_s: np.ndarray
    intent: np.ndarray
    urgency: np.ndarray
    context_urgency: np.ndarray     #: the part of the urgency the context determines (no noise, no latent term)
    amplitude_mps2: np.ndarray
    peak_time_s: np.ndarray
    overridden: np.ndarray
    would_override: np.ndarray
    override_start_s: np.ndarray    #: first press of the throttle, relative to t0 (NaN: none)
    override_end_s: np.ndarray      #: last release decision, relative to t0 (NaN: none)
    blocked_s: np.ndarray
    speed_t0_mps: np.ndarray
    gap_t0_m: np.ndarray
    #: what the ACC made of each episode's reference policy output (:data:`copacc.data.twin.acc.REF_STATUS`
    #: codes; all 0 without a policy) and why a refused one was refused ("" otherwise), both (n,)
    reference_status: np.ndarray | None = None
    reference_reasons: np.ndarray | None = None

    def _derive(self, rows: slice, cols: np.ndarray | slice) -> dict[str, np.ndarray]:
        rec = {ch: arr[rows, cols] for ch, arr in self.rec.items()}
        T = next(iter(rec.values())).shape[0]
        w = [x[cols] for x in self.wander]
        _, ay, jy = _wander(*w, np.arange(T) * self.dt_s, derivatives=True)
        return derive_state(rec, self.enc.subset(cols), self.cfg, self.t0_s[cols], self.t_end_s[cols],
                            self.t_signal_s[cols], self.t_signal_return_s[cols], ay, jy, self.dt_s)

    def episode_state(self, col: int) -> dict[str, np.ndarray]:
        """Noise-free state of episode ``col`` over its own steps, each channel shape ``(n_steps[col],)``."""
        st = self._derive(slice(0, int(self.n_steps[col])), slice(col, col + 1))
        return {ch: arr[:, 0] for ch, arr in st.items()}

    @property
    def state(self) -> dict[str, np.ndarray]:
        """Noise-free state of the whole batch, each channel shape ``(T, n)`` (computed on access)."""
        return self._derive(slice(None), slice(None))


def _episode_noise(seeds: np.ndarray, T: int) -> tuple[np.ndarray, ...]:
    """Per-episode random streams: lead-speed and pedal white noise (n, T) float32 and wander sinusoids (n, 6).

    Each episode draws from its own generator, so an episode's noise does not depend on which other
    episodes share its batch.
    """
    n = len(seeds)
    lead = np.empty((n, T), np.float32)
    pedal = np.empty((n, T), np.float32)
    om = np.empty((n, 6))
    ph = np.empty((n, 6))
    gain = np.empty((n, 6))
    for i, sd in enumerate(seeds):
        g = np.random.default_rng(int(sd))
        lead[i] = g.standard_normal(T, np.float32)
        pedal[i] = g.standard_normal(T, np.float32)
        om[i, :3] = g.uniform(0.2, 0.6, 3)
        om[i, 3:] = g.uniform(1.5, 3.5, 3)
        ph[i] = g.uniform(0.0, 2 * np.pi, 6)
        gain[i] = g.uniform(0.5, 1.5, 6)
    return lead, pedal, om, ph, gain


def _wander(amp_m: np.ndarray, om: np.ndarray, ph: np.ndarray, gain: np.ndarray, t_s: np.ndarray,
            derivatives: bool) -> tuple[np.ndarray, ...]:
    """Lane-keeping wander at times ``t_s`` (T,): position (T, n) and, if asked, acceleration and jerk.

    Three slow components (0.2–0.6 rad/s) carry the amplitude, three fast corrective ones
    (1.5–3.5 rad/s) a quarter of it. float32 throughout.
    """
    a = (amp_m[:, None] / np.sqrt(3.0) * np.array([1, 1, 1, 0.25, 0.25, 0.25])[None] * gain).astype(np.float32)
    om32, ph32 = om.astype(np.float32), ph.astype(np.float32)
    t = np.asarray(t_s, np.float32)[:, None]
    shape = (len(t), len(amp_m))
    y = np.zeros(shape, np.float32)
    ay = np.zeros(shape, np.float32) if derivatives else None
    jy = np.zeros(shape, np.float32) if derivatives else None
    for j in range(6):
        arg = om32[:, j] * t + ph32[:, j]      # (T, n)
        sn = np.sin(arg)
        y += a[:, j] * sn
        if derivatives:
            ay -= (a[:, j] * om32[:, j] ** 2) * sn
            jy -= (a[:, j] * om32[:, j] ** 3) * np.cos(arg)
    return (y, ay, jy) if derivatives else (y,)


def simulate_batch(enc: Encounters, cfg: TwinConfig, d: DriverConfig | DriverParams, seeds: np.ndarray,
                   policy: AccReferencePolicy | None = None, policy_mask: np.ndarray | None = None,
                   reference_time_gap_s: np.ndarray | None = None,
                   reference_keep_cruise: np.ndarray | None = None) -> BatchResult:
    """Simulate a batch of encounters of one driver.

    Parameters
    ----------
    enc : Encounters
        Initial conditions, ``n`` episodes.
    cfg : TwinConfig
        Twin parameters (vehicle, ACC, traffic, simulation).
    d : DriverConfig or DriverParams
        The driver's personal parameters (one driver, or per-episode arrays for a mixed batch).
    seeds : (n,) int
        One seed per episode for its per-step noise (lead speed, pedal modulation, wander).
    policy : AccReferencePolicy, optional
        Acceleration-reference hook for the ACC; off by default.
    policy_mask : (n,) bool, optional
        The episodes whose overtakes ask the policy (default: every ACC episode); the others keep
        the generic ACC.
    reference_time_gap_s : (n,) float, optional
        Overtaking assist: while an episode's reference is on, only collision avoidance inside this
        time gap (s) holds the ACC back (NaN: the usual following law).
    reference_keep_cruise : (n,) bool, optional
        Episodes whose reference only opens the assist window (the generic cruise law is kept).
    """
    enc = dataclasses.replace(enc, lane_change_s=enc.lane_change_s.copy())   # shortened at t0 when close
    n = enc.n
    dt = cfg.sim.dt_s
    T = int(round(cfg.sim.max_episode_s / dt))
    veh, ac, tr = cfg.vehicle, cfg.acc, cfg.traffic
    W = tr.lane_width_m
    manual = enc.trip_code == TRIP_CODES["manual"]
    shared = enc.trip_code == TRIP_CODES["shared"]
    acc_on = ~manual
    policy_on = np.ones(n, bool) if policy_mask is None else np.asarray(policy_mask, bool)
    if policy_on.shape != (n,):
        raise ValueError(f"policy_mask must have shape ({n},), got {policy_on.shape}")

    # behavioural style: log-normal, weakly correlated with the urgency noise
    rho = d.behaviour_intent_corr
    noise_sd = np.asarray(d.intent_noise, float)
    z_u = np.where(noise_sd > 0, enc.intent_eps / np.where(noise_sd > 0, noise_sd, 1.0), 0.0)
    steer_style = np.exp(d.behaviour_spread * (rho * z_u + np.sqrt(1 - rho**2) * enc.steer_style))
    pedal_style = np.exp(d.behaviour_spread * (rho * z_u + np.sqrt(1 - rho**2) * enc.pedal_style))
    pedal_sd = d.pedal_noise_mps2 * pedal_style
    lead_noise, pedal_noise, wo, wp, wg = _episode_noise(np.asarray(seeds), T)
    w_amp = np.broadcast_to(np.asarray(d.lane_keep_noise_m * steer_style, float), (n,)).copy()
    w_a = w_amp[:, None] / np.sqrt(3.0) * np.array([1, 1, 1, 0.25, 0.25, 0.25])[None] * wg   # (n, 6) m
    if policy is None and reference_time_gap_s is None and reference_keep_cruise is None and USE_KERNEL:
        from copacc.data.twin.kernel import simulate_episodes
        rec_k, o, n_k, T_k = simulate_episodes(enc, cfg, d, T, pedal_sd, w_a, wo, wp, lead_noise, pedal_noise)
        return BatchResult(dt_s=dt, rec=rec_k, enc=enc, cfg=cfg, wander=(w_amp, wo, wp, wg), n_steps=n_k,
                           complete=o["k_end"] < T, t0_s=o["t0"], t_end_s=o["t_end"], t_signal_s=o["sig_out"],
                           t_signal_return_s=o["sig_ret"], lane_change_s=enc.lane_change_s,
                           intent=o["intent"].astype(int), urgency=o["u_t0"], context_urgency=o["u_ctx_t0"],
                           amplitude_mps2=o["amp"], peak_time_s=o["tpk"], overridden=(o["overridden"] > 0) & shared,
                           would_override=o["would"] > 0, override_start_s=o["ovr_start"],
                           override_end_s=o["ovr_end"], blocked_s=o["blocked"] * dt, speed_t0_mps=o["v_t0"],
                           gap_t0_m=o["gap_t0"], reference_status=np.zeros(n, np.int8),
                           reference_reasons=np.full(n, "", dtype=object))
    lead_noise, pedal_noise = lead_noise.T, pedal_noise.T          # (T, n): one row per step

    rec = {ch: np.empty((T, n), np.float32) for ch in _LOOP_CHANNELS}

    # --- dynamic state -------------------------------------------------------------------------
    x = np.zeros(n)
    v = enc.v0_mps.copy()
    a = np.zeros(n)
    pt = Powertrain(veh, n)
    pt.reset(v, a, enc.grade_rad)
    acc = Acc(ac, n)
    acc.reset(np.zeros(n))
    if reference_time_gap_s is not None:
        acc.ref_time_gap = np.broadcast_to(np.asarray(reference_time_gap_s, float), (n,)).copy()
    if reference_keep_cruise is not None:
        acc.ref_keep_cruise = np.broadcast_to(np.asarray(reference_keep_cruise, bool), (n,)).copy()
    xL = enc.gap0_m.copy()
    vL = enc.lead_speed_mps.copy()
    aL = np.zeros(n)
    x1 = enc.lane1_x0_m.copy()
    v1 = enc.lane1_speed_mps.copy()
    devL = np.zeros(n)
    # the accelerator pedal (%): a manual driver starts holding the cruise position
    pedal = np.where(manual, np.clip(100.0 * drag_accel(v, veh) / traction_limit(v, veh), 0.0, 100.0), 0.0)
    a_brk = np.zeros(n)
    p_noise = np.zeros(n)
    phase = np.zeros(n, np.int8)
    t_want = np.full(n, _NEVER)
    t_sig = np.full(n, _NEVER)
    t0 = np.full(n, _NEVER)
    t_end = np.full(n, _NEVER)
    t_ret = np.full(n, _NEVER)
    sig_out = np.full(n, np.nan)
    sig_ret = np.full(n, np.nan)
    n_steps = np.full(n, T)
    intent = np.full(n, -1)
    u_t0 = np.full(n, np.nan)
    u_ctx_t0 = np.full(n, np.nan)
    amp = np.zeros(n)
    tpk = np.ones(n)
    sustain = np.zeros(n)
    v_t0 = np.full(n, np.nan)
    gap_t0 = np.full(n, np.nan)
    ovr = np.zeros(n, bool)            # the driver's foot is on the throttle to override (shared trips)
    overridden = np.zeros(n, bool)
    would = np.zeros(n, bool)
    ovr_start = np.full(n, np.nan)
    ovr_end = np.full(n, np.nan)
    press_timer = np.zeros(n)
    release_timer = np.zeros(n)
    blocked_time = np.zeros(n)
    v_cap = enc.v_des_mps + d.pass_speed_margin_kmh * KMH
    ou_a = np.exp(-dt / tr.lead_speed_tau_s)
    ou_b = tr.lead_speed_noise_mps * np.sqrt(1 - ou_a**2)
    p_a = np.exp(-dt / 1.0)
    p_b = np.sqrt(1 - p_a**2)
    keep = d.pass_min_rel_speed_kmh * KMH
    lat_ok = VEHICLE_WIDTH_M + 0.3
    car_len = tr.car_length_m
    jmax = veh.driver_jerk_max_mps3 * dt
    jlead = tr.lead_jerk_max_mps3 * dt
    up, down = d.pedal_apply_rate_pct_s * dt, d.pedal_release_rate_pct_s * dt
    pedal_amp = np.where(manual, pedal_sd, 0.0)
    hesitant = manual & enc.hesitates
    rows = np.arange(n)
    sig_lead = np.where(enc.signal_out_mode == SIGNAL_BEFORE, enc.signal_out_s, 0.3)

    for k in range(T):
        t = k * dt
        devL, aL = lead_step(t, devL, aL, vL, lead_noise[k], enc, rows, ou_a, ou_b, jlead)
        y = lateral_position(t, t0, t_end, enc, W, w_a, wo, wp)
        rel1, rel1_last, gap_b, a1 = platoon_step(x, x1, v, v1, y, enc, car_len, veh.length_m)
        gapL, lead_in, rel1_t, l1_in, has_t, gapT, vT = perceive(x, xL, vL, v1, y, rel1, rel1_last, enc, ac, W)
        closing1 = np.maximum(v1 - v, 0.0)
        blocked = enc.lane1_present & (rel1_last < np.maximum(d.gap_accept_front_m, d.gap_accept_front_s * v)) & \
            (gap_b < d.gap_accept_rear_s * closing1 + 2.0)

        # --- phase transitions
        closing = np.maximum(v - vL, 0.0)
        stuck = (closing < 1.0) & (gapL < ac.sensor_range_m) & (enc.v_des_mps - v > d.trigger_stuck_deficit_kmh * KMH)
        anticipate = enc.anticipates & acc_on & acc.following & (acc.a_req < -0.3)
        flying_ok = ~hesitant    # a hesitant manual driver first settles behind the lead (full IIDM)
        followed = (enc.follow_until_s > 0.0) & (gapL < 3.0 * v + 10.0)   # a long following stretch is over
        go = (phase == 0) & (t >= 2.0) & (t >= enc.follow_until_s) & (
            ((gapL < v * enc.trigger_thw_s + closing * enc.trigger_ttc_s) & flying_ok) | stuck | anticipate | followed)
        t_want = np.where(go, t, t_want)
        phase[go] = 1
        waiting = (phase == 1) | (phase == 2)
        blocked_time += waiting & blocked
        go = (phase == 1) & (t - t_want >= enc.check_delay_s) & ~blocked
        t_sig = np.where(go, t, t_sig)
        phase[go] = 2
        start = (phase == 2) & (t - t_sig >= sig_lead) & (t >= cfg.sim.warmup_s) & ~blocked
        if start.any():
            t0 = np.where(start, t, t0)
            phase[start] = 3
            on = np.where(enc.signal_out_mode == SIGNAL_BEFORE, t_sig,
                          np.where(enc.signal_out_mode == SIGNAL_AFTER, t + enc.signal_out_s, np.nan))
            sig_out = np.where(start, on, sig_out)
            # close behind the lead, the driver steers out more briskly (at most _LC_PER_THW x the headway)
            thw0 = gapL / np.maximum(v, 1.0)
            quick = np.maximum(d.lane_change_min_s, _LC_PER_THW * thw0)
            enc.lane_change_s[:] = np.where(start, np.minimum(enc.lane_change_s, quick), enc.lane_change_s)
            u_ctx = urgency((enc.v_des_mps - v) / KMH, gapL / np.maximum(v, 1.0), 0.0, d)
            u = u_ctx + enc.intent_eps + enc.intent_latent
            u_ctx_t0 = np.where(start, u_ctx, u_ctx_t0)
            it = choose_intent(u, d)
            A, tp = profile_parameters(it, u, enc.z_amp, enc.z_tp, d)
            intent = np.where(start, it, intent)
            u_t0 = np.where(start, u, u_t0)
            amp = np.where(start, A, amp)
            tpk = np.where(start, tp, tpk)
            sustain = np.where(start, profile_sustain(it, d), sustain)
            v_t0 = np.where(start, v, v_t0)
            gap_t0 = np.where(start, gapL, gap_t0)
            asks = start & acc_on & policy_on
            if policy is not None and np.any(asks):
                idx = np.flatnonzero(asks)
                now = {"speed": v, "accel_long": a, "lateral_position": y, "target_distance": gapL,
                       "target_rel_speed": vL - v, "target_accel": aL}
                acc.set_reference(idx, *policy(_policy_context(rec, k, idx, enc, now, dt)), t0=t)
        if (phase >= 3).any():
            margin = (x - veh.length_m) - (xL + enc.lead_length_m)
            # a signalling driver switches the right indicator on when the return is this close
            soon = (d.return_margin_m - margin) <= enc.signal_ret_s * np.maximum(v - vL, 0.1)
            ret_on = (phase == 3) & (enc.signal_ret_mode == SIGNAL_BEFORE) & np.isnan(sig_ret) & soon & \
                (t - t0 >= enc.lane_change_s)
            sig_ret = np.where(ret_on, t, sig_ret)
            go = (phase == 3) & (t - t0 >= enc.lane_change_s) & (margin >= d.return_margin_m)
            t_end = np.where(go, t, t_end)
            late = np.where(enc.signal_ret_mode == SIGNAL_AFTER, t + enc.signal_ret_s,
                            np.where(enc.signal_ret_mode == SIGNAL_BEFORE, t, np.nan))
            sig_ret = np.where(go & np.isnan(sig_ret), late, sig_ret)
            phase[go] = 4
            go = (phase == 4) & (t - t_end >= enc.return_change_s)
            t_ret = np.where(go, t, t_ret)
            phase[go] = 5
            go = (phase == 5) & (t - t_ret >= cfg.sim.post_s) & (pedal <= 0.0) | ((phase == 5) & manual &
                                                                                  (t - t_ret >= cfg.sim.post_s))
            n_steps = np.where(go, k, n_steps)
            phase[go] = 6
        passing = phase == 3
        after = (phase >= 3) & (phase < 6)

        # --- driver's desired acceleration: the profile (from t0 on, also after the pass) under the
        # speed cap; while passing also a minimum speed advantage over the lead (phased in over ~1 s)
        a_keep = 0.3 * (vL + keep - v) * (1.0 - np.exp(-np.maximum(t - t0, 0.0)))
        prof = np.minimum(desired_accel(t - t0, amp, tpk, sustain), 0.6 * (v_cap - v))
        a_des = np.where(passing, np.minimum(np.maximum(desired_accel(t - t0, amp, tpk, sustain), a_keep),
                                             0.6 * (v_cap - v)), 0.0)
        # after the pass the wish fades (time constant _RELAX_S); the driver releases once wanting no more
        # than the ACC gives, or no more acceleration at all (e.g. above the set speed)
        fade = np.exp(-np.maximum(t - t_end, 0.0) / _RELAX_S)
        a_want = np.where(passing, a_des, np.where(after, prof * fade, 0.0))
        p_noise = p_a * p_noise + p_b * pedal_noise[k]
        overlap = np.abs(y) < lat_ok
        ahead_overlap = overlap & (gapL > 0.0)
        # while still behind the lead laterally: a closing speed the driver can cancel before the safety gap
        # ... and the same behind a passing-lane vehicle ahead
        a_safe = np.where(ahead_overlap, _safe_accel(gapL, v, vL, 0.5), np.inf)   # pulling out: closer
        ahead1 = enc.lane1_present & (np.abs(y - W) < lat_ok) & (rel1_t > 0.0)
        a_safe = np.minimum(a_safe, np.where(ahead1, _safe_accel(rel1_t, v, v1, 1.2), np.inf))
        a_pass = np.minimum(a_des, a_safe)
        a_want = np.minimum(a_want, a_safe)
        acc_req = acc.step(v, enc.v_set_mps, has_t, gapT, vT, dt, t=t, active=acc_on)
        if manual.any():
            # IIDM car following within range; about to pull out, the driver accepts a closer approach
            interact = ahead_overlap & (phase < 3) & (gapL < d.idm_range_m)
            thw = enc.follow_thw_s * np.where(phase >= 1, 0.6, 1.0)
            man_target = np.where(passing, a_pass, idm_accel(v, enc.v_des_mps, gapL, v - vL, d, interact, thw))
        else:
            man_target = a_pass
        # --- override decision (ACC trips): press after a reaction time of shortfall, release after one of
        # wanting no more than the ACC gives
        short = a_des - acc_req
        pressing = passing & acc_on & (a_des >= d.override_min_desired_mps2) & (short > d.override_tolerance_mps2)
        press_timer = np.where(pressing, press_timer + dt, 0.0)
        press = press_timer >= enc.override_reaction_s
        first = press & ~would & acc_on
        ovr_start = np.where(first, t - t0, ovr_start)
        would |= press & acc_on
        new_ovr = press & shared & ~ovr
        satisfied = a_want < np.maximum(acc_req, 0.0) + d.release_tolerance_mps2
        release_timer = np.where(ovr & satisfied, release_timer + dt, 0.0)
        release = ovr & ((release_timer >= enc.release_reaction_s) | (phase >= 5) & (t - t_ret >= 10.0))
        ovr_end = np.where(release, t - t0, ovr_end)
        ovr = (ovr | new_ovr) & ~release
        # --- the human's pedals
        a_tgt = np.where(manual, man_target, np.where(passing, a_pass, a_want))
        a_tgt = a_tgt + (pedal_amp + ovr * pedal_sd) * p_noise
        drag = drag_accel(v, veh)
        trac = traction_limit(v, veh)
        wants_brake = manual & (a_tgt < -drag - _COAST_BRAKE_MPS2)
        p_tgt = np.where((manual & ~wants_brake) | ovr, np.clip(100.0 * (a_tgt + drag) / trac, 0.0, 100.0), 0.0)
        pedal = pedal + np.clip(p_tgt - pedal, -down, up)
        braking = wants_brake & (pedal <= 0.0)
        a_brk = np.where(braking, a_brk + np.clip(a_tgt - a_brk, -jmax, jmax), -drag)
        a_ped = pedal / 100.0 * trac - drag
        driver_in = acc_on & (pedal > 0.0) & (a_ped > acc_req)
        overridden |= (pedal > 0.0) & passing & shared     # the act: the throttle pressed while passing
        a_cmd = np.where(manual, np.where(braking, a_brk, a_ped), np.where(driver_in, a_ped, acc_req))

        record(rec, k, v=v, a=a, pedal=pedal, braking=braking, acc_req=acc_req,
               acc_mode=driver_in * 2 + acc.following, has_t=has_t, gapT=gapT, vT=vT, aL=aL, a1=a1,
               lead_in=lead_in, l1_in=l1_in, y=y, gapL=gapL, rel1=rel1, enc=enc, passing=passing, a_des=a_des,
               phase=phase)
        a, v, x, vL, xL, v1, x1 = integrate(pt, a_cmd, v, x, aL, vL, xL, a1, v1, x1, enc, dt)
        if k % 200 == 0 and not (phase < 6).any():
            T = k + 1
            break

    complete = phase == 6
    t0, t_end, t_sig = (np.where(z >= _NEVER, np.nan, z) for z in (t0, t_end, t_sig))
    rec = {ch: arr[:T] for ch, arr in rec.items()}
    _log.debug('simulated %d episodes, %d steps', n, T)
    return BatchResult(dt_s=dt, rec=rec, enc=enc, cfg=cfg, wander=(w_amp, wo, wp, wg),
                       n_steps=np.minimum(n_steps + 1, T), complete=complete,
                       t0_s=t0, t_end_s=t_end, t_signal_s=sig_out, t_signal_return_s=sig_ret,
                       lane_change_s=enc.lane_change_s,
                       intent=intent, urgency=u_t0, context_urgency=u_ctx_t0, amplitude_mps2=amp, peak_time_s=tpk,
                       overridden=overridden & shared, would_override=would,
                       override_start_s=ovr_start, override_end_s=ovr_end, blocked_s=blocked_time * dt,
                       speed_t0_mps=v_t0, gap_t0_m=gap_t0, reference_status=acc.ref_status.copy(),
                       reference_reasons=acc.ref_reasons.copy())


def _safe_accel(gap: np.ndarray, v: np.ndarray, v_ahead: np.ndarray, time_gap_s: float) -> np.ndarray:
    """The most a driver accelerates behind a vehicle ``gap`` ahead: the closing speed stays below what a
    comfortable 2 m/s^2 cancels before the safety gap (2 m + ``time_gap_s``); inside it they brake (m/s²)."""
    safety = 2.0 + time_gap_s * v
    return np.sqrt(4.0 * np.maximum(gap - safety, 0.0)) - (v - v_ahead) - 0.5 * np.maximum(safety - gap, 0.0)


def _policy_context(rec: dict[str, np.ndarray], k: int, idx: np.ndarray, enc: Encounters,
                    now: dict[str, np.ndarray], dt: float) -> dict[str, np.ndarray]:
    """Context handed to an ACC reference policy at t0 (noise-free state; ``now`` = values at step k)."""
    step = int(round(0.02 / dt))
    rows = np.clip(np.arange(k - int(round(5.0 / dt)), k, step), 0, max(k - 1, 0))  # (250,) before t0
    ctx: dict[str, np.ndarray] = {
        "episode": np.asarray(idx), "speed": now["speed"][idx], "target_rel_speed": now["target_rel_speed"][idx],
        "target_distance": now["target_distance"][idx], "target_accel": now["target_accel"][idx],
        "acc_set_speed": enc.v_set_mps[idx], "speed_limit": enc.speed_limit_mps[idx],
    }
    for ch, cur in now.items():
        past = rec[ch][rows][:, idx].T.astype(float) if k > 0 else np.repeat(cur[idx, None], 250, 1)
        ctx[f"window/{ch}"] = np.concatenate([past, cur[idx, None]], axis=1)  # (m, 251)
    return ctx
