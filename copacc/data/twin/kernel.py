"""The simulator's step loop compiled with numba: one episode at a time, every step in machine code.

:func:`copacc.data.twin.simulate.simulate_batch` steps a batch of encounters with NumPy arrays over
episodes: ~300 array operations per 10 ms step, most of their time Python's call overhead (0.9 ms a
step for the 245 episodes of the default twin). The physics of one step is a few hundred scalar
operations per episode and episodes do not interact, so :func:`run_episodes` loops over episodes
and, inside, over steps in compiled code — the equations of the NumPy loop in the same order
(:mod:`copacc.data.twin.stages`, :mod:`~copacc.data.twin.acc`, :mod:`~copacc.data.twin.driver`,
:mod:`~copacc.data.twin.vehicle`). NumPy cannot express it without the per-step Python loop: every step
depends on the previous one through branching state (phases, timers, the ACC's ring buffer of delayed
measurements, its jerk limiter).

An episode is stepped until it has finished (phase 6) with the throttle released. The NumPy loop runs
every episode until the batch's last one has finished and stops at the next multiple of 200 steps; a
release after an episode's finish counts only up to that step (:func:`batch_steps`; the caller keeps
the earlier override end when the release came later). Transcendental functions are the C library's
(NumPy may use its own SIMD kernels), so the results agree with the NumPy loop within the determinism
contract (:mod:`copacc.reproducibility`), not to the bit; ``tests/data/twin/test_kernel.py`` checks
it. The kernel has no ACC reference-policy hook: runs with a policy (the closed loop) use the NumPy loop.

Examples
--------
>>> import numpy as np
>>> batch_steps(np.array([150, 410]), np.array([True, True]), 24000)
601
>>> batch_steps(np.array([150, 410]), np.array([True, False]), 24000)
24000
"""

from __future__ import annotations

import math
from collections import namedtuple

import numba
import numpy as np

__all__ = ["Settings", "Episodes", "Driver", "Outputs", "N_REC", "run_episodes", "batch_steps"]

_NEVER = 1e9
_COAST_BRAKE_MPS2 = 0.3
_RELAX_S = 2.0
_LC_PER_THW = 4.0
_KMH = 1.0 / 3.6
_G = 9.81
_SIGNAL_BEFORE, _SIGNAL_AFTER = 0, 1
#: the loop's recorded channels, in :data:`copacc.data.twin.simulate._LOOP_CHANNELS` order
N_REC = 15

#: scalar settings (floats; ``delay_steps`` an int): simulation, traffic, ACC, vehicle
Settings = namedtuple("Settings", (
    "dt", "n_steps", "lane_w", "lat_ok", "car_len", "ego_len", "jmax", "jlead", "ou_a", "ou_b", "p_a", "p_b",
    "warmup", "post", "time_gap", "s0", "sensor_range", "k_cruise", "k_e", "k_v", "k_ea", "k_va", "closing_min",
    "decel_min", "jerk_max", "tloss_offset", "reacc_delay", "reacc_amax", "reacc_jmax", "delay_steps",
    "rho_cda_half", "mass", "g_crr", "power_w", "accel_min", "lag"))
#: per-episode inputs, each (n,): the encounter and what the loop derives from it before the first step
Episodes = namedtuple("Episodes", (
    "v0", "gap0", "lead_len", "lead_speed", "lane1_x0", "lane1_speed", "lane1_platoon", "sin_grade", "trig_thw",
    "trig_ttc", "check_delay", "follow_until", "follow_thw", "lane_change", "return_change", "sig_out_s",
    "sig_ret_s", "ovr_react", "rel_react", "intent_eps", "intent_latent", "z_amp", "z_tp", "v_des", "v_set",
    "pedal_sd", "pedal_amp", "sig_lead", "keep", "v_cap", "up", "down", "manual", "shared", "lane1_present",
    "anticipates", "hesitant", "sig_out_mode", "sig_ret_mode"))
#: per-episode driver parameters, each (n,) float
Driver = namedtuple("Driver", (
    "gap_front_m", "gap_front_s", "gap_rear_s", "stuck_deficit_kmh", "lc_min", "return_margin", "idm_amax",
    "idm_b", "idm_s0", "idm_range", "ovr_min_des", "ovr_tol", "rel_tol", "thw_ref", "deficit_ref_kmh",
    "gap_weight", "th_lo", "th_hi", "amp0", "amp1", "amp2", "tp0", "tp1", "tp2", "amp_gain", "amp_noise",
    "tp_noise", "sus0", "sus1", "sus2"))
#: per-episode outputs, each (n,) float (times episode-relative, s; NaN / 1e9 where it did not happen)
Outputs = namedtuple("Outputs", (
    "t0", "t_end", "sig_out", "sig_ret", "lane_change", "intent", "u_t0", "u_ctx_t0", "amp", "tpk",
    "overridden", "would", "ovr_start", "ovr_end", "ovr_end_before", "k_release", "blocked", "v_t0", "gap_t0",
    "k_end", "k_stop"))


def batch_steps(k_end: np.ndarray, complete: np.ndarray, n_steps: int) -> int:
    """The number of steps the NumPy loop records for a batch: it stops after the first step ``k`` that is a
    multiple of 200 once every episode has finished (``k_end``: the step of each finish), else runs all
    ``n_steps``."""
    if not np.all(complete):
        return int(n_steps)
    k = int(np.max(k_end))
    return min(int(n_steps), (k + 199) // 200 * 200 + 1)


@numba.njit(cache=True, inline="always")
def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


@numba.njit(cache=True, inline="always")
def _lc_shape(t_rel: float, duration: float) -> float:
    s = _clip(t_rel / duration, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@numba.njit(cache=True, inline="always")
def _desired(t_rel: float, amp: float, t_peak: float, sustain: float) -> float:
    x = max(t_rel, 0.0) / t_peak
    bump = x * math.exp(1.0 - x)
    return amp * (bump if x <= 1.0 else sustain + (1.0 - sustain) * bump)


@numba.njit(cache=True, inline="always")
def _safe(gap: float, v: float, v_ahead: float, tg: float) -> float:
    safety = 2.0 + tg * v
    return math.sqrt(4.0 * max(gap - safety, 0.0)) - (v - v_ahead) - 0.5 * max(safety - gap, 0.0)


@numba.njit(cache=True, inline="always")
def _drag(v: float, s: Settings) -> float:
    return (s.rho_cda_half * v * v) / s.mass + s.g_crr


@numba.njit(cache=True, inline="always")
def _traction(v: float, s: Settings) -> float:
    return min(s.power_w / (s.mass * max(v, 1.0)), 0.5 * _G)


@numba.njit(cache=True)
def _interp(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """np.interp of one value (held at the ends)."""
    n = len(xp)
    if not x > xp[0]:
        return fp[0] if x == x else x
    if x >= xp[n - 1]:
        return fp[n - 1]
    j = 0
    while xp[j + 1] <= x:
        j += 1
    if x == xp[j]:
        return fp[j]
    return (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) * (x - xp[j]) + fp[j]


@numba.njit(cache=True)
def _idm(v: float, v0: float, gap: float, dv: float, d: Driver, i: int, interact: bool, T: float) -> float:
    """The IIDM of :func:`copacc.data.twin.driver.idm_accel`, for episode ``i``."""
    a_max, b = d.idm_amax[i], d.idm_b[i]
    ratio = v / v0
    if ratio <= 1.0:
        free = a_max * (1.0 - math.pow(ratio, 4.0))
    else:
        free = -b * (1.0 - math.pow(ratio, -a_max * 4.0 / b))
    if not interact:
        return free
    s_star = d.idm_s0[i] + max(0.0, v * T + v * dv / (2.0 * math.sqrt(a_max * b)))
    z = s_star / max(gap, 0.5)
    if not math.isfinite(z):
        z = 0.0
    if ratio <= 1.0:
        if z >= 1.0:
            return a_max * (1.0 - z * z)
        safe_free = max(free, 1e-3)
        return safe_free * (1.0 - math.pow(z, min(2.0 * a_max / safe_free, 50.0)))
    return free + a_max * (1.0 - z * z) if z >= 1.0 else free


@numba.njit(cache=True)
def _start(i: int, t: float, v: float, gapL: float, t_sig: float, e: Episodes, d: Driver, o: Outputs) -> None:
    """The start of the passing phase (t0): signal, lane-change time, urgency, intent and desired profile."""
    mode = e.sig_out_mode[i]
    o.sig_out[i] = t_sig if mode == _SIGNAL_BEFORE else (t + e.sig_out_s[i] if mode == _SIGNAL_AFTER else np.nan)
    quick = max(d.lc_min[i], _LC_PER_THW * (gapL / max(v, 1.0)))
    o.lane_change[i] = min(o.lane_change[i], quick)
    deficit = (e.v_des[i] - v) / _KMH
    close = _clip(1.0 - (gapL / max(v, 1.0)) / d.thw_ref[i], 0.0, 1.0)
    u_ctx = max(deficit, 0.0) / d.deficit_ref_kmh[i] + d.gap_weight[i] * close + 0.0 + 0.0
    u = u_ctx + e.intent_eps[i] + e.intent_latent[i]
    it = 2 if u >= d.th_hi[i] else (1 if u >= d.th_lo[i] else 0)
    amp = d.amp2[i] if it == 2 else (d.amp1[i] if it == 1 else d.amp0[i])
    tp = d.tp2[i] if it == 2 else (d.tp1[i] if it == 1 else d.tp0[i])
    u_ref = d.th_hi[i] if it == 2 else (d.th_lo[i] if it == 1 else 0.0)
    ctx = _clip(1.0 + d.amp_gain[i] * (u - u_ref), 0.3, 2.5)
    o.t0[i], o.u_ctx_t0[i], o.u_t0[i], o.intent[i] = t, u_ctx, u, it
    o.amp[i] = amp * ctx * math.exp(d.amp_noise[i] * e.z_amp[i])
    o.tpk[i] = tp * math.exp(d.tp_noise[i] * e.z_tp[i])
    o.v_t0[i], o.gap_t0[i] = v, gapL


@numba.njit(cache=True)
def run_episodes(s: Settings, e: Episodes, d: Driver, lead_t: np.ndarray, lead_dv: np.ndarray,
                 lead_acc: np.ndarray, acc_speeds: np.ndarray, acc_caps: np.ndarray, w_a: np.ndarray,
                 w_om: np.ndarray, w_ph: np.ndarray, lead_noise: np.ndarray, pedal_noise: np.ndarray,
                 rec: np.ndarray, o: Outputs) -> None:
    """Step every episode; write the loop record ``rec`` (N_REC, n, T) float32 and the outputs ``o``.

    ``lead_noise`` / ``pedal_noise`` are (n, T) float32, ``lead_*`` (n, M) and ``w_*`` (n, 6) float64;
    ``o.lane_change`` holds each encounter's lane-change time on entry (it is shortened at t0).
    """
    for i in range(len(e.v0)):
        _episode(i, s, e, d, lead_t, lead_dv, lead_acc, acc_speeds, acc_caps, w_a, w_om, w_ph, lead_noise,
                 pedal_noise, rec, o)


@numba.njit(cache=True)
def _episode(i: int, s: Settings, e: Episodes, d: Driver, lead_t: np.ndarray, lead_dv: np.ndarray,
             lead_acc: np.ndarray, acc_speeds: np.ndarray, acc_caps: np.ndarray, w_a: np.ndarray, w_om: np.ndarray,
             w_ph: np.ndarray, lead_noise: np.ndarray, pedal_noise: np.ndarray, rec: np.ndarray,
             o: Outputs) -> None:
    """One episode, step by step: the body of :func:`copacc.data.twin.simulate.simulate_batch`'s loop."""
    dt, W = s.dt, s.lane_w
    manual, shared, acc_on = e.manual[i] != 0, e.shared[i] != 0, e.manual[i] == 0
    lane1 = e.lane1_present[i] != 0
    M = lead_t.shape[1]
    D = s.delay_steps
    buf = np.empty((D + 1, 4))                    # the ACC's delayed measurements (ring buffer)
    # --- state
    x, v, a = 0.0, e.v0[i], 0.0
    u_pt = 0.0 + _drag(v, s) + _G * e.sin_grade[i]
    a_req, had_t, reacc, t_loss, following = 0.0, False, False, np.inf, False
    xL, vL, aL, x1, v1, devL = e.gap0[i], e.lead_speed[i], 0.0, e.lane1_x0[i], e.lane1_speed[i], 0.0
    pedal = _clip(100.0 * _drag(v, s) / _traction(v, s), 0.0, 100.0) if manual else 0.0
    a_brk, p_noise, phase = 0.0, 0.0, 0
    t_want = t_sig = t0 = t_end = t_ret = _NEVER
    sig_ret = np.nan
    amp, tpk, sustain = 0.0, 1.0, 0.0
    ovr = overridden = would = False
    ovr_start = ovr_end = np.nan
    press_timer = release_timer = blocked_time = 0.0
    k_end, k_release, ovr_end_before = s.n_steps, -1, np.nan
    kk = 0
    o.k_stop[i] = s.n_steps - 1
    for k in range(s.n_steps):
        t = k * dt
        # lead vehicle
        devL = s.ou_a * devL + s.ou_b * np.float64(lead_noise[i, k])
        j_ep = 0
        for m in range(M):
            if t >= lead_t[i, m]:
                j_ep += 1
        jj = max(j_ep - 1, 0)
        dv_ep = lead_dv[i, jj] if j_ep > 0 else 0.0
        a_ep = lead_acc[i, jj] if j_ep > 0 else 0.5
        vL_tgt = max(e.lead_speed[i] + devL + dv_ep, 5.0)
        aL = aL + _clip(_clip(vL_tgt - vL, -a_ep, a_ep) - aL, -s.jlead, s.jlead)
        # lateral position: lane changes + wander
        wander = 0.0
        for j in range(1, 6):
            wander += w_a[i, j] * math.sin(w_om[i, j] * t + w_ph[i, j])
        wander = w_a[i, 0] * math.sin(w_om[i, 0] * t + w_ph[i, 0]) + wander
        y = W * (_lc_shape(t - t0, o.lane_change[i]) - _lc_shape(t - t_end, e.return_change[i])) + wander
        # passing-lane platoon
        rel1 = x1 - x
        rel1_last = rel1 - e.lane1_platoon[i]
        gap_b = -rel1 - s.car_len - s.ego_len
        behind = (y > 0.3) and (gap_b > 0.0)
        v1_tgt = min(e.lane1_speed[i], v + 0.3 * (gap_b - 1.5 * v1)) if behind else e.lane1_speed[i]
        a1 = _clip(v1_tgt - v1, -6.0, 1.5)
        # radar
        gapL = xL - x
        lead_in = (abs(y) < s.tloss_offset) and (gapL > 0.0) and (gapL < s.sensor_range)
        rel1_t = rel1_last if rel1_last > 0.0 else rel1
        l1_in = lane1 and (abs(y - W) < s.tloss_offset) and (rel1_t > 0.0) and (rel1_t < s.sensor_range)
        has_t = lead_in or l1_in
        gapT = gapL if lead_in else (rel1_t if l1_in else np.nan)
        vT = vL if lead_in else (v1 if l1_in else np.nan)
        closing1 = max(v1 - v, 0.0)
        blocked = lane1 and (rel1_last < max(d.gap_front_m[i], d.gap_front_s[i] * v)) and \
            (gap_b < d.gap_rear_s[i] * closing1 + 2.0)
        # phase transitions
        closing = max(v - vL, 0.0)
        stuck = (closing < 1.0) and (gapL < s.sensor_range) and (e.v_des[i] - v > d.stuck_deficit_kmh[i] * _KMH)
        anticipate = (e.anticipates[i] != 0) and acc_on and following and (a_req < -0.3)
        flying_ok = e.hesitant[i] == 0
        followed = (e.follow_until[i] > 0.0) and (gapL < 3.0 * v + 10.0)
        if phase == 0 and t >= 2.0 and t >= e.follow_until[i] and (
                ((gapL < v * e.trig_thw[i] + closing * e.trig_ttc[i]) and flying_ok) or stuck or anticipate or followed):
            t_want, phase = t, 1
        if phase == 1 or phase == 2:
            blocked_time += 1.0 if blocked else 0.0
        if phase == 1 and t - t_want >= e.check_delay[i] and not blocked:
            t_sig, phase = t, 2
        if phase == 2 and t - t_sig >= e.sig_lead[i] and t >= s.warmup and not blocked:
            _start(i, t, v, gapL, t_sig, e, d, o)
            t0, phase = t, 3
            amp, tpk = o.amp[i], o.tpk[i]
            it = int(o.intent[i])
            sustain = d.sus2[i] if it == 2 else (d.sus1[i] if it == 1 else d.sus0[i])
        if phase >= 3:
            margin = (x - s.ego_len) - (xL + e.lead_len[i])
            soon = (d.return_margin[i] - margin) <= e.sig_ret_s[i] * max(v - vL, 0.1)
            if phase == 3 and e.sig_ret_mode[i] == _SIGNAL_BEFORE and np.isnan(sig_ret) and soon and \
                    t - t0 >= o.lane_change[i]:
                sig_ret = t
            if phase == 3 and t - t0 >= o.lane_change[i] and margin >= d.return_margin[i]:
                t_end = t
                if np.isnan(sig_ret):
                    rm = e.sig_ret_mode[i]
                    sig_ret = t + e.sig_ret_s[i] if rm == _SIGNAL_AFTER else (t if rm == _SIGNAL_BEFORE else np.nan)
                phase = 4
            if phase == 4 and t - t_end >= e.return_change[i]:
                t_ret, phase = t, 5
            if phase == 5 and t - t_ret >= s.post and (pedal <= 0.0 or manual):
                k_end, phase = k, 6
        passing = phase == 3
        after = phase >= 3 and phase < 6
        # the driver's wish
        a_keep = 0.3 * (vL + e.keep[i] - v) * (1.0 - math.exp(-max(t - t0, 0.0)))
        wish = _desired(t - t0, amp, tpk, sustain)
        prof = min(wish, 0.6 * (e.v_cap[i] - v))
        a_des = min(max(wish, a_keep), 0.6 * (e.v_cap[i] - v)) if passing else 0.0
        fade = math.exp(-max(t - t_end, 0.0) / _RELAX_S)
        a_want = a_des if passing else (prof * fade if after else 0.0)
        p_noise = s.p_a * p_noise + s.p_b * np.float64(pedal_noise[i, k])
        ahead_overlap = (abs(y) < s.lat_ok) and (gapL > 0.0)
        a_safe = _safe(gapL, v, vL, 0.5) if ahead_overlap else np.inf
        if lane1 and (abs(y - W) < s.lat_ok) and (rel1_t > 0.0):
            a_safe = min(a_safe, _safe(rel1_t, v, v1, 1.2))
        a_pass = min(a_des, a_safe)
        a_want = min(a_want, a_safe)
        # --- the ACC (copacc.data.twin.acc.Acc.step, no reference policy)
        if D == 0:
            ht, g_d, vt_d, vs_d = has_t, gapT, vT, v
        else:
            if kk == 0:
                for q in range(D + 1):
                    buf[q, 0], buf[q, 1], buf[q, 2], buf[q, 3] = 1.0 if has_t else 0.0, gapT, vT, v
            slot = kk % (D + 1)
            ht, g_d, vt_d, vs_d = buf[slot, 0] > 0.5, buf[slot, 1], buf[slot, 2], buf[slot, 3]
            buf[slot, 0], buf[slot, 1], buf[slot, 2], buf[slot, 3] = 1.0 if has_t else 0.0, gapT, vT, v
            kk += 1
        lost = had_t and not ht
        t_loss = 0.0 if lost else t_loss + dt
        reacc = (reacc or lost) and (not ht) and (v < e.v_set[i] - 0.5)
        a_cruise = max(s.k_cruise * (e.v_set[i] - v), s.closing_min)
        err = g_d - s.s0 - s.time_gap * vs_d if ht else 0.0
        dvt = vt_d - vs_d if ht else 0.0
        if err >= 0.0:
            a_follow = max(s.k_e * err + s.k_v * dvt, s.closing_min)
        else:
            a_follow = s.k_ea * err + s.k_va * dvt
        if not ht:
            a_follow = np.inf
        cap = _interp(v, acc_speeds, acc_caps)
        jerk = s.jerk_max
        if reacc and t_loss < s.reacc_delay:
            a_cruise = min(a_cruise, 0.0)
        if reacc:
            cap = min(cap, s.reacc_amax)
            jerk = min(jerk, s.reacc_jmax)
        following = ht and (a_follow <= a_cruise)
        target = _clip(min(a_cruise, a_follow), s.decel_min, cap)
        up_j = (s.jerk_max if a_req < 0.0 else jerk) * dt
        acc_req = a_req + _clip(target - a_req, -s.jerk_max * dt, up_j)
        if not acc_on:
            acc_req = 0.0
        a_req, had_t = acc_req, ht
        # --- manual driving: IIDM car following
        man_target = a_pass
        if manual and not passing:
            interact = ahead_overlap and phase < 3 and gapL < d.idm_range[i]
            thw = e.follow_thw[i] * (0.6 if phase >= 1 else 1.0)
            man_target = _idm(v, e.v_des[i], gapL, v - vL, d, i, interact, thw)
        # --- override decision
        pressing = passing and acc_on and (a_des >= d.ovr_min_des[i]) and (a_des - acc_req > d.ovr_tol[i])
        press_timer = press_timer + dt if pressing else 0.0
        press = press_timer >= e.ovr_react[i]
        if press and not would and acc_on:
            ovr_start = t - t0
        would = would or (press and acc_on)
        new_ovr = press and shared and not ovr
        satisfied = a_want < max(acc_req, 0.0) + d.rel_tol[i]
        release_timer = release_timer + dt if (ovr and satisfied) else 0.0
        release = ovr and ((release_timer >= e.rel_react[i]) or (phase >= 5 and t - t_ret >= 10.0))
        if release:
            if phase == 6:                        # after the finish: counts only if the batch still runs
                ovr_end_before, k_release = ovr_end, k
            ovr_end = t - t0
        ovr = (ovr or new_ovr) and not release
        # --- the pedals
        a_tgt = man_target if manual else (a_pass if passing else a_want)
        a_tgt = a_tgt + (e.pedal_amp[i] + (e.pedal_sd[i] if ovr else 0.0)) * p_noise
        drag = _drag(v, s)
        trac = _traction(v, s)
        wants_brake = manual and (a_tgt < -drag - _COAST_BRAKE_MPS2)
        p_tgt = _clip(100.0 * (a_tgt + drag) / trac, 0.0, 100.0) if ((manual and not wants_brake) or ovr) else 0.0
        pedal = pedal + _clip(p_tgt - pedal, -e.down[i], e.up[i])
        braking = wants_brake and (pedal <= 0.0)
        a_brk = a_brk + _clip(a_tgt - a_brk, -s.jmax, s.jmax) if braking else -drag
        a_ped = pedal / 100.0 * trac - drag
        driver_in = acc_on and (pedal > 0.0) and (a_ped > acc_req)
        overridden = overridden or ((pedal > 0.0) and passing and shared)
        if manual:
            a_cmd = a_brk if braking else a_ped
        else:
            a_cmd = a_ped if driver_in else acc_req
        # --- record (the state before integrating)
        rec[0, i, k] = v
        rec[1, i, k] = a
        rec[2, i, k] = pedal
        rec[3, i, k] = 1.0 if braking else 0.0
        rec[4, i, k] = acc_req
        rec[5, i, k] = (2.0 if driver_in else 0.0) + (1.0 if following else 0.0)
        rec[6, i, k] = 1.0 if has_t else 0.0
        rec[7, i, k] = gapT
        rec[8, i, k] = vT - v
        rec[9, i, k] = aL if lead_in else (a1 if l1_in else np.nan)
        rec[10, i, k] = y
        rec[11, i, k] = gapL
        rec[12, i, k] = rel1 if lane1 else np.nan
        rec[13, i, k] = a_des + 0.0 if passing else np.nan      # + 0.0: +0, as the NumPy loop records it
        rec[14, i, k] = phase
        # --- integrate (explicit Euler; the powertrain's first-order lag)
        p_target = _clip(a_cmd + drag, s.accel_min, trac)
        u_pt = u_pt + (p_target - u_pt) * (dt / s.lag)
        a = u_pt - drag - _G * e.sin_grade[i]
        v = max(v + a * dt, 0.0)
        x = x + v * dt
        vL = vL + aL * dt
        xL = xL + vL * dt
        v1 = v1 + a1 * dt
        x1 = x1 + v1 * dt
        if phase == 6 and not ovr:               # nothing the outputs hold changes any more
            o.k_stop[i] = k
            break
    o.t_end[i], o.sig_ret[i], o.overridden[i], o.would[i] = t_end, sig_ret, overridden, would
    o.ovr_start[i], o.ovr_end[i], o.ovr_end_before[i], o.k_release[i] = ovr_start, ovr_end, ovr_end_before, k_release
    o.blocked[i], o.k_end[i] = blocked_time, k_end


def _per_episode(value: object, n: int) -> np.ndarray:
    """A driver parameter (a scalar of one driver, or an (n,) array of a mixed batch) as (n,) float64."""
    return np.ascontiguousarray(np.broadcast_to(np.asarray(value, float), (n,)), dtype=float)


def _settings(cfg: object, T: int) -> Settings:
    sim, veh, ac, tr = cfg.sim, cfg.vehicle, cfg.acc, cfg.traffic
    dt = sim.dt_s
    ou_a = np.exp(-dt / tr.lead_speed_tau_s)                 # NumPy's exp, as the NumPy loop takes it
    p_a = np.exp(-dt / 1.0)
    return Settings(
        dt=dt, n_steps=int(T), lane_w=tr.lane_width_m, lat_ok=1.9 + 0.3, car_len=tr.car_length_m, ego_len=veh.length_m,
        jmax=veh.driver_jerk_max_mps3 * dt, jlead=tr.lead_jerk_max_mps3 * dt, ou_a=float(ou_a),
        ou_b=float(tr.lead_speed_noise_mps * np.sqrt(1 - ou_a**2)), p_a=float(p_a), p_b=float(np.sqrt(1 - p_a**2)),
        warmup=sim.warmup_s, post=sim.post_s, time_gap=ac.time_gap_s, s0=ac.standstill_gap_m,
        sensor_range=ac.sensor_range_m, k_cruise=ac.cruise_gain_per_s, k_e=ac.closing_gap_gain_per_s2,
        k_v=ac.closing_speed_gain_per_s, k_ea=ac.avoid_gap_gain_per_s2, k_va=ac.avoid_speed_gain_per_s,
        closing_min=ac.closing_decel_min_mps2, decel_min=ac.decel_min_mps2, jerk_max=ac.jerk_max_mps3,
        tloss_offset=ac.target_loss_offset_m, reacc_delay=ac.reacc_delay_s, reacc_amax=ac.reacc_accel_max_mps2,
        reacc_jmax=ac.reacc_jerk_max_mps3, delay_steps=int(round(ac.response_delay_s / dt)),
        rho_cda_half=0.5 * veh.air_density_kgpm3 * veh.drag_area_m2, mass=veh.mass_kg,
        g_crr=_G * veh.rolling_resistance, power_w=veh.max_power_kw * 1e3, accel_min=veh.accel_min_mps2,
        lag=veh.actuator_lag_s)


def _episodes(enc: object, d: object, cfg: object, pedal_sd: np.ndarray) -> Episodes:
    from copacc.data.twin.scenario import SIGNAL_BEFORE, TRIP_CODES
    n = len(enc.v0_mps)
    dt = cfg.sim.dt_s
    manual = enc.trip_code == TRIP_CODES["manual"]
    f = lambda a: np.ascontiguousarray(a, dtype=float)
    return Episodes(
        v0=f(enc.v0_mps), gap0=f(enc.gap0_m), lead_len=f(enc.lead_length_m), lead_speed=f(enc.lead_speed_mps),
        lane1_x0=f(enc.lane1_x0_m), lane1_speed=f(enc.lane1_speed_mps), lane1_platoon=f(enc.lane1_platoon_m),
        sin_grade=f(np.sin(enc.grade_rad)), trig_thw=f(enc.trigger_thw_s), trig_ttc=f(enc.trigger_ttc_s),
        check_delay=f(enc.check_delay_s), follow_until=f(enc.follow_until_s), follow_thw=f(enc.follow_thw_s),
        lane_change=f(enc.lane_change_s), return_change=f(enc.return_change_s), sig_out_s=f(enc.signal_out_s),
        sig_ret_s=f(enc.signal_ret_s), ovr_react=f(enc.override_reaction_s), rel_react=f(enc.release_reaction_s),
        intent_eps=f(enc.intent_eps), intent_latent=f(enc.intent_latent), z_amp=f(enc.z_amp), z_tp=f(enc.z_tp),
        v_des=f(enc.v_des_mps), v_set=f(enc.v_set_mps), pedal_sd=_per_episode(pedal_sd, n),
        pedal_amp=f(np.where(manual, pedal_sd, 0.0)),
        sig_lead=f(np.where(enc.signal_out_mode == SIGNAL_BEFORE, enc.signal_out_s, 0.3)),
        keep=_per_episode(d.pass_min_rel_speed_kmh * _KMH, n), v_cap=f(enc.v_des_mps + d.pass_speed_margin_kmh * _KMH),
        up=_per_episode(d.pedal_apply_rate_pct_s * dt, n), down=_per_episode(d.pedal_release_rate_pct_s * dt, n),
        manual=f(manual), shared=f(enc.trip_code == TRIP_CODES["shared"]), lane1_present=f(enc.lane1_present),
        anticipates=f(enc.anticipates), hesitant=f(manual & enc.hesitates), sig_out_mode=f(enc.signal_out_mode),
        sig_ret_mode=f(enc.signal_ret_mode))


def _driver(d: object, n: int) -> Driver:
    from copacc.data.twin.config import INTENTS
    p = lambda v: _per_episode(v, n)
    lo, hi = d.intent_thresholds
    amp = [p(d.profile_amplitude_mps2[k]) for k in INTENTS]
    tp = [p(d.profile_peak_time_s[k]) for k in INTENTS]
    sus = [p(d.profile_sustain[k]) for k in INTENTS]
    return Driver(
        gap_front_m=p(d.gap_accept_front_m), gap_front_s=p(d.gap_accept_front_s), gap_rear_s=p(d.gap_accept_rear_s),
        stuck_deficit_kmh=p(d.trigger_stuck_deficit_kmh), lc_min=p(d.lane_change_min_s),
        return_margin=p(d.return_margin_m), idm_amax=p(d.idm_accel_max_mps2), idm_b=p(d.idm_decel_comfort_mps2),
        idm_s0=p(d.idm_standstill_gap_m), idm_range=p(d.idm_range_m), ovr_min_des=p(d.override_min_desired_mps2),
        ovr_tol=p(d.override_tolerance_mps2), rel_tol=p(d.release_tolerance_mps2), thw_ref=p(d.intent_thw_ref_s),
        deficit_ref_kmh=p(d.intent_deficit_ref_kmh), gap_weight=p(d.intent_gap_weight), th_lo=p(lo), th_hi=p(hi),
        amp0=amp[0], amp1=amp[1], amp2=amp[2], tp0=tp[0], tp1=tp[1], tp2=tp[2],
        amp_gain=p(d.amplitude_context_gain), amp_noise=p(d.amplitude_noise), tp_noise=p(d.peak_time_noise),
        sus0=sus[0], sus1=sus[1], sus2=sus[2])


def simulate_episodes(enc: object, cfg: object, d: object, T: int, pedal_sd: np.ndarray, w_a: np.ndarray,
                      wo: np.ndarray, wp: np.ndarray, lead_noise: np.ndarray, pedal_noise: np.ndarray
                      ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray, int]:
    """Run :func:`run_episodes` on a batch of encounters ``enc`` (whose ``lane_change_s`` it shortens in
    place, as the NumPy loop does).

    Returns the loop record (each channel (T_batch, n) float32; an episode's rows from its ``n_steps``
    on are not simulated), the outputs (:data:`Outputs` fields, (n,) each; times with 1e9 as NaN), the
    number of recorded steps per episode (n,) and T_batch (:func:`batch_steps`).
    """
    from copacc.data.twin.simulate import _LOOP_CHANNELS
    n = len(enc.v0_mps)
    e = _episodes(enc, d, cfg, pedal_sd)
    init = {"t0": _NEVER, "t_end": _NEVER, "sig_out": np.nan, "intent": -1.0, "u_t0": np.nan, "u_ctx_t0": np.nan,
            "amp": 0.0, "tpk": 1.0, "v_t0": np.nan, "gap_t0": np.nan}
    o = Outputs(**{k: (e.lane_change.copy() if k == "lane_change" else np.full(n, init.get(k, 0.0)))
                   for k in Outputs._fields})
    rec = np.empty((N_REC, n, T), np.float32)     # (channel, episode, step); untouched pages cost nothing
    f = lambda a: np.ascontiguousarray(a, dtype=float)
    run_episodes(_settings(cfg, T), e, _driver(d, n), f(enc.lead_ep_t_s), f(enc.lead_ep_dv_mps),
                 f(enc.lead_ep_accel_mps2), f(cfg.acc.accel_max_speeds_mps), f(cfg.acc.accel_max_mps2), f(w_a), f(wo),
                 f(wp), np.ascontiguousarray(lead_noise), np.ascontiguousarray(pedal_noise), rec, o)
    out = {k: getattr(o, k) for k in Outputs._fields}
    complete = out["k_end"] < T
    T_b = batch_steps(out["k_end"], complete, T)
    late = out["k_release"] > T_b - 1                # a release after the NumPy loop would have stopped
    out["ovr_end"] = np.where(late, out["ovr_end_before"], out["ovr_end"])
    for k in ("t0", "t_end"):
        out[k] = np.where(out[k] >= _NEVER, np.nan, out[k])
    enc.lane_change_s[:] = out["lane_change"]
    n_steps = np.minimum(np.where(complete, out["k_end"], T).astype(int) + 1, T_b)
    return {ch: rec[j, :, :T_b].T for j, ch in enumerate(_LOOP_CHANNELS)}, out, n_steps, T_b
