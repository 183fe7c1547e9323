"""The stages of one simulator step (:func:`copacc.data.twin.simulate.simulate_batch`), as functions.

Each takes the state arrays of the batch (one value per episode) and returns the new values; the
step loop calls them in this order: the lead vehicle (:func:`lead_step`), the ego's lateral position
(:func:`lateral_position`), the passing-lane platoon (:func:`platoon_step`), the radar
(:func:`perceive`); then — inside the loop, since they switch many states at once — the phase
transitions, the driver's wish, the override decision and the pedals; finally :func:`record` and
:func:`integrate`. The arithmetic is the loop's, in the same order: the data sets are byte-identical
to those of the single-function loop.

Examples
--------
>>> import numpy as np
>>> lane_change_shape(np.array([-1.0, 0.0, 2.0, 4.0, 9.0]), np.array(4.0)).tolist()
[0.0, 0.0, 0.5, 1.0, 1.0]
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["lane_change_shape", "lead_step", "lateral_position", "platoon_step", "perceive", "record", "integrate"]


def lane_change_shape(t_rel: np.ndarray, duration: np.ndarray) -> np.ndarray:
    """Quintic lane-change position shape (0..1) at time ``t_rel`` (s) after the start."""
    s = np.clip(t_rel / duration, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def lead_step(t: float, devL: np.ndarray, aL: np.ndarray, vL: np.ndarray, noise_k: np.ndarray, enc: Any,
              rows: np.ndarray, ou_a: float, ou_b: float, jlead: float) -> tuple[np.ndarray, np.ndarray]:
    """The lead vehicle: episodes towards new target speeds (jerk and acceleration limited) + OU noise.

    Returns its speed deviation (m/s) and acceleration (m/s²).
    """
    devL = ou_a * devL + ou_b * noise_k
    j_ep = (t >= enc.lead_ep_t_s).sum(axis=1)
    jj = np.maximum(j_ep - 1, 0)
    dv_ep = np.where(j_ep > 0, enc.lead_ep_dv_mps[rows, jj], 0.0)
    a_ep = np.where(j_ep > 0, enc.lead_ep_accel_mps2[rows, jj], 0.5)
    vL_tgt = np.maximum(enc.lead_speed_mps + devL + dv_ep, 5.0)
    aL = aL + np.clip(np.clip(vL_tgt - vL, -a_ep, a_ep) - aL, -jlead, jlead)
    return devL, aL


def lateral_position(t: float, t0: np.ndarray, t_end: np.ndarray, enc: Any, lane_width_m: float, w_a: np.ndarray,
                     wo: np.ndarray, wp: np.ndarray) -> np.ndarray:
    """The ego's lateral position (m, 0 = own lane centre): quintic lane changes (out at t0, back at t_end)
    plus the lane-keeping wander."""
    return lane_width_m * (lane_change_shape(t - t0, enc.lane_change_s) -
                           lane_change_shape(t - t_end, enc.return_change_s)) + (w_a * np.sin(wo * t + wp)).sum(axis=1)


def platoon_step(x: np.ndarray, x1: np.ndarray, v: np.ndarray, v1: np.ndarray, y: np.ndarray, enc: Any,
                 car_len: float, ego_len: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The passing-lane platoon: free at its own speed, but its first vehicle follows the ego once the ego
    moves into the passing lane ahead of it (time gap 1.5 s).

    Returns the gaps to its first and last vehicle (m, rear bumper to ego front), the gap of the ego's
    rear to the vehicle behind (m) and the platoon's acceleration (m/s²).
    """
    rel1 = x1 - x
    rel1_last = rel1 - enc.lane1_platoon_m
    gap_b = -rel1 - car_len - ego_len
    behind = (y > 0.3) & (gap_b > 0.0)
    v1_tgt = np.where(behind, np.minimum(enc.lane1_speed_mps, v + 0.3 * (gap_b - 1.5 * v1)), enc.lane1_speed_mps)
    a1 = np.clip(v1_tgt - v1, -6.0, 1.5)
    return rel1, rel1_last, gap_b, a1


def perceive(x: np.ndarray, xL: np.ndarray, vL: np.ndarray, v1: np.ndarray, y: np.ndarray, rel1: np.ndarray,
             rel1_last: np.ndarray, enc: Any, ac: Any, lane_width_m: float) -> tuple[np.ndarray, ...]:
    """The radar target in the ego's lane: the lead, else the passing-lane platoon once the ego is there.

    Returns ``gapL, lead_in, rel1_t, l1_in, has_t, gapT, vT``: the gap to the lead (m), whether it is the
    target, the gap to the platoon's target vehicle (m), whether that is the target, whether there is a
    target, and the target's distance (m) and speed (m/s), NaN without one.
    """
    gapL = xL - x
    lead_in = (np.abs(y) < ac.target_loss_offset_m) & (gapL > 0.0) & (gapL < ac.sensor_range_m)
    rel1_t = np.where(rel1_last > 0.0, rel1_last, rel1)
    l1_in = enc.lane1_present & (np.abs(y - lane_width_m) < ac.target_loss_offset_m) & (rel1_t > 0.0) & \
        (rel1_t < ac.sensor_range_m)
    has_t = lead_in | l1_in
    gapT = np.where(lead_in, gapL, np.where(l1_in, rel1_t, np.nan))
    vT = np.where(lead_in, vL, np.where(l1_in, v1, np.nan))
    return gapL, lead_in, rel1_t, l1_in, has_t, gapT, vT


def record(rec: dict[str, np.ndarray], k: int, *, v: np.ndarray, a: np.ndarray, pedal: np.ndarray,
           braking: np.ndarray, acc_req: np.ndarray, acc_mode: np.ndarray, has_t: np.ndarray, gapT: np.ndarray,
           vT: np.ndarray, aL: np.ndarray, a1: np.ndarray, lead_in: np.ndarray, l1_in: np.ndarray, y: np.ndarray,
           gapL: np.ndarray, rel1: np.ndarray, enc: Any, passing: np.ndarray, a_des: np.ndarray,
           phase: np.ndarray) -> None:
    """Write the state at step ``k`` (before integrating) into the loop's channels ``rec[...][k]``."""
    rec["speed"][k] = v
    rec["accel_long"][k] = a
    rec["throttle"][k] = pedal
    rec["brake"][k] = braking
    rec["acc_accel_request"][k] = acc_req
    rec["acc_mode"][k] = acc_mode                # 0 cruise, 1 following, 2/3 override
    rec["target_valid"][k] = has_t
    rec["target_distance"][k] = gapT
    rec["target_rel_speed"][k] = vT - v
    rec["target_accel"][k] = np.where(lead_in, aL, np.where(l1_in, a1, np.nan))
    rec["lateral_position"][k] = y
    rec["lead_gap"][k] = gapL
    rec["lane1_gap"][k] = np.where(enc.lane1_present, rel1, np.nan)
    rec["desired_accel"][k] = np.where(passing, a_des + 0.0, np.nan)     # + 0.0: no signed zero (np.maximum's sign of 0 varies)
    rec["phase"][k] = phase


def integrate(pt: Any, a_cmd: np.ndarray, v: np.ndarray, x: np.ndarray, aL: np.ndarray,
              vL: np.ndarray, xL: np.ndarray, a1: np.ndarray, v1: np.ndarray, x1: np.ndarray, enc: Any,
              dt: float) -> tuple[np.ndarray, ...]:
    """One explicit Euler step of the ego (through its powertrain), the lead and the platoon.

    Returns ``a, v, x, vL, xL, v1, x1`` (m/s², m/s, m).
    """
    a = pt.step(a_cmd, v, enc.grade_rad, dt)
    v = np.maximum(v + a * dt, 0.0)
    x = x + v * dt
    vL = vL + aL * dt
    xL = xL + vL * dt
    v1 = v1 + a1 * dt
    x1 = x1 + v1 * dt
    return a, v, x, vL, xL, v1, x1
