"""A generic, deliberately conservative ACC, vectorised over episodes.

Law (per step, per episode):

* **cruise**: ``a_c = k_c (v_set - v)``, above the set speed floored at ``closing_decel_min_mps2``;
* **following** (a target in the ego lane within sensor range), constant time-gap spacing error
  ``e = gap - s0 - h v`` and ``dv = v_target - v``: gap closing ``a_f = k_e e + k_v dv`` when
  ``e >= 0`` (Milanés–Shladover gains 0.04 / 0.8), floored at the comfort deceleration
  ``closing_decel_min_mps2``; collision avoidance with gains 0.8 / 0.23 when ``e < 0``; the request
  is ``min(a_c, a_f)`` (Xiao et al. 2017 structure);
* the request is capped by a speed-dependent table (production-like, ≈0.6–0.8 m/s² at highway
  speed), floored at ``decel_min_mps2`` and rate limited to ``jerk_max_mps3`` (ISO 22179);
* the following law sees the radar (target present, gap, target speed) and the ego speed
  ``response_delay_s`` late: the dead time of perception, planning and actuation that measured ACC
  response times show (OpenACC: 0.8–1.1 s; Makridis et al. 2020: 1.7–2.5 s);
* when the target is lost laterally (the ego leaves its lane during a lane change) the ACC holds
  its speed for ``reacc_delay_s`` and then re-accelerates gently (``reacc_accel_max_mps2``,
  ``reacc_jerk_max_mps3``) until it has a new target or is within 0.5 m/s of the set speed.

An optional *acceleration-reference policy* replaces the cruise part over the passing phase with a
profile (see :class:`AccReferencePolicy`); the following law and every limit still apply, the
jerk limit relaxed to the ISO bound only. A reference is a wish, never an override of safety: the
ACC **refuses** one that cannot be a profile (wrong shape, fewer than 2 points, a non-finite value,
a duration that is not finite, not positive or above ``reference_max_duration_s``) and keeps its
generic law for that overtake; it **clips** one outside ``[reference_accel_min_mps2, 2.0]`` m/s² (counted as clipped when by more
than 0.05 m/s²); and
while a reference is on, the speed law ``k_c (v_set + reference_speed_margin_kmh - v)`` still caps
it. Optionally (:attr:`Acc.ref_time_gap`, per episode) the ACC runs an *overtaking assist* while the
reference is on, as production ACCs do when the driver signals to pass: the gap-keeping part of the
following law is released and only collision avoidance acts, inside a shorter overtaking time gap
(ISO 15622 allows time gaps down to 0.8 s); with :attr:`Acc.ref_keep_cruise` the reference only opens
that window and the generic cruise law stays (the assist alone, a control). Each overtake's outcome is in :attr:`Acc.ref_status` (:data:`REF_STATUS`), the reasons of the
refusals in :attr:`Acc.ref_reasons` (per episode), and every refusal or clip is logged.

Examples
--------
>>> import numpy as np
>>> from copacc.data.twin.config import AccConfig
>>> from copacc.data.twin.acc import Acc
>>> acc = Acc(AccConfig(), n=1)
>>> acc.reset(np.zeros(1))
>>> a = acc.step(v=np.array([30.0]), v_set=np.array([35.0]), has_target=np.array([False]),
...              gap=np.array([np.nan]), v_target=np.array([np.nan]), dt=0.01)
>>> round(float(a[0]), 3)  # jerk limited: 2.5 m/s^3 * 0.01 s
0.025
"""

from __future__ import annotations

import logging
from typing import Any, Protocol

import numpy as np

from copacc.data.twin.config import AccConfig

__all__ = ["Acc", "AccReferencePolicy", "ISO_ACCEL_MAX_MPS2", "REF_STATUS"]

_log = logging.getLogger(__name__)

#: ISO 22179 acceleration bound above 20 m/s, used while a reference policy drives the ACC.
ISO_ACCEL_MAX_MPS2 = 2.0
#: what became of an overtake's reference (:attr:`Acc.ref_status` codes)
REF_STATUS = {0: "none", 1: "accepted", 2: "clipped", 3: "refused"}
_REF_POINTS = 201   # references are kept on this many points of normalised time
_CLIP_TOL_MPS2 = 0.05   # a profile is counted as clipped when it leaves the envelope by more than this


class AccReferencePolicy(Protocol):
    """Hook that gives the ACC an acceleration reference for an overtake.

    Called once per overtake at its start (t0) with a batch of pre-manoeuvre contexts; returns the
    profiles ``(m, L)`` in m/s² over normalised time [0, 1] and their durations ``(m,)`` in s.
    ``context`` maps names to arrays: ``episode``, the batch columns of the overtakes (int, ``(m,)``),
    scalars at t0 (``speed``, ``target_rel_speed``,
    ``target_distance``, ``acc_set_speed``, ``speed_limit``, ``target_accel``) of shape ``(m,)``
    and the noise-free 50 Hz context-window channels ``window/<channel>`` of shape ``(m, 251)``
    covering [t0 - 5 s, t0].
    """

    def __call__(self, context: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]: ...


class Acc:
    """Vectorised ACC controller with internal state (mode, jerk limiter, target-loss timer).

    Parameters
    ----------
    cfg : AccConfig
        Controller parameters.
    n : int
        Number of episodes controlled at once.
    """

    def __init__(self, cfg: AccConfig, n: int) -> None:
        self.cfg = cfg
        self.n = n
        self.a_req = np.zeros(n)            # (n,) last request, m/s^2
        self.had_target = np.zeros(n, bool)
        self.reacc = np.zeros(n, bool)      # re-acceleration after target loss
        self.t_since_loss = np.full(n, np.inf)
        self.following = np.zeros(n, bool)  # the following law was the active one
        self.ref_profile: np.ndarray | None = None   # (n, L) policy reference
        self.ref_t0 = np.full(n, np.nan)
        self.ref_duration = np.full(n, np.nan)
        self.ref_time_gap = np.full(n, np.nan)   # (n,) s, overtaking assist's time gap while the reference is on
        self.ref_keep_cruise = np.zeros(n, bool)  # (n,) the reference opens the assist window only (cruise law kept)
        self.ref_status = np.zeros(n, np.int8)   # (n,) REF_STATUS code of each episode's reference
        self.ref_reasons = np.full(n, "", dtype=object)   # (n,) why an episode's reference was refused
        self._buf: np.ndarray | None = None  # (D + 1, 4, n) ring buffer of delayed measurements
        self._k = 0

    def _delayed(self, has_target: np.ndarray, gap: np.ndarray, v_target: np.ndarray, v: np.ndarray,
                 dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The measurements of ``response_delay_s`` ago (the first ones until the buffer has filled)."""
        D = int(round(self.cfg.response_delay_s / dt))
        if D == 0:
            return has_target, gap, v_target, v
        now = np.stack([has_target.astype(float), gap, v_target, v])
        if self._buf is None:
            self._buf = np.repeat(now[None], D + 1, axis=0)
        slot = self._k % (D + 1)
        old = self._buf[slot].copy()
        self._buf[slot] = now
        self._k += 1
        return old[0] > 0.5, old[1], old[2], old[3]

    def reset(self, a0: np.ndarray) -> None:
        self.a_req = np.asarray(a0, float).copy()

    def set_reference(self, idx: np.ndarray, profiles: Any, durations: Any, t0: float) -> None:
        """Install policy profiles for episodes ``idx`` starting at episode time ``t0``.

        Refuses (generic law for the overtake) or clips what a policy returns, never raises: see
        the module docstring. ``profiles`` ``(m, L)`` m/s² over normalised time, ``durations`` ``(m,)`` s.
        """
        idx = np.asarray(idx, int)
        m = len(idx)
        try:
            P = np.asarray(profiles, float)
            D = np.asarray(durations, float)
        except (TypeError, ValueError) as err:
            return self._refuse(idx, np.ones(m, bool), f"not numeric ({err})")
        if P.ndim != 2 or P.shape[0] != m or P.shape[1] < 2 or D.shape != (m,):
            return self._refuse(idx, np.ones(m, bool), f"profiles of shape {P.shape} and durations of shape "
                                f"{D.shape}; expected ({m}, L >= 2) and ({m},)")
        c = self.cfg
        bad_p = ~np.all(np.isfinite(P), axis=1)
        bad_d = ~np.isfinite(D) | (D <= 0) | (D > c.reference_max_duration_s)
        self._refuse(idx, bad_p, "a non-finite profile value")
        self._refuse(idx, bad_d & ~bad_p, f"a duration not in (0, {c.reference_max_duration_s:g}] s")
        ok = ~(bad_p | bad_d)
        if not ok.any():
            return None
        P, D, rows = P[ok], D[ok], idx[ok]
        lo, hi = c.reference_accel_min_mps2, ISO_ACCEL_MAX_MPS2
        clipped = np.any((P < lo - _CLIP_TOL_MPS2) | (P > hi + _CLIP_TOL_MPS2), axis=1)
        if clipped.any():
            _log.debug("acc reference: %d of %d profile(s) outside [%g, %g] m/s^2 clipped", int(clipped.sum()),
                      len(P), lo, hi)
        P = np.clip(P, lo, hi)
        # onto the ACC's own grid of normalised time (so that policies may use any L)
        pos = np.linspace(0.0, P.shape[1] - 1, _REF_POINTS)
        i0 = np.minimum(pos.astype(int), P.shape[1] - 2)
        w = pos - i0
        if self.ref_profile is None:
            self.ref_profile = np.zeros((self.n, _REF_POINTS))
        self.ref_profile[rows] = (1 - w) * P[:, i0] + w * P[:, i0 + 1]
        self.ref_t0[rows] = t0
        self.ref_duration[rows] = D
        self.ref_status[rows] = np.where(clipped, 2, 1)
        return None

    def _refuse(self, idx: np.ndarray, mask: np.ndarray, reason: str) -> None:
        """Keep the generic law for episodes ``idx[mask]``; count and log why."""
        k = int(np.sum(mask))
        if k == 0:
            return
        self.ref_status[idx[mask]] = 3
        self.ref_reasons[idx[mask]] = reason
        _log.warning("acc reference refused for %d overtake(s): %s; the generic ACC law drives them", k, reason)

    def accel_cap(self, v: np.ndarray) -> np.ndarray:
        """Speed-dependent acceleration cap (m/s²)."""
        return np.interp(v, self.cfg.accel_max_speeds_mps, self.cfg.accel_max_mps2)

    def step(self, v: np.ndarray, v_set: np.ndarray, has_target: np.ndarray, gap: np.ndarray,
             v_target: np.ndarray, dt: float, t: float | None = None,
             active: np.ndarray | None = None) -> np.ndarray:
        """Compute the acceleration request (m/s²) for one step.

        Parameters
        ----------
        v, v_set : (n,) ego speed and set speed, m/s.
        has_target : (n,) bool, a target is in the ego lane within sensor range.
        gap, v_target : (n,) bumper-to-bumper distance (m) and target speed (m/s); ignored without target.
        dt : step, s.
        t : episode time, s (needed only with a reference policy installed).
        active : (n,) bool, episodes where the ACC is engaged; elsewhere the request is 0.
        """
        c = self.cfg
        has_target, gap, v_target, v_seen = self._delayed(np.asarray(has_target, bool), np.asarray(gap, float),
                                                          np.asarray(v_target, float), np.asarray(v, float), dt)
        lost = self.had_target & ~has_target
        self.t_since_loss = np.where(lost, 0.0, self.t_since_loss + dt)
        self.reacc = (self.reacc | lost) & ~has_target & (v < v_set - 0.5)

        ref_on = np.zeros(self.n, bool)
        if self.ref_profile is not None and t is not None:
            tau = (t - self.ref_t0) / self.ref_duration
            ref_on = np.isfinite(tau) & (tau >= 0.0) & (tau <= 1.0)
        # overtaking assist (ref_time_gap finite): a shorter time gap while the reference is on
        tg = np.where(ref_on & np.isfinite(self.ref_time_gap), self.ref_time_gap, c.time_gap_s)

        # speed control; above the set speed (after an override) it slows at most at the comfort floor
        a_cruise = np.maximum(c.cruise_gain_per_s * (v_set - v), c.closing_decel_min_mps2)
        e = np.where(has_target, gap - c.standstill_gap_m - tg * v_seen, 0.0)
        dv = np.where(has_target, v_target - v_seen, 0.0)
        a_follow = np.where(e >= 0.0,
                            c.closing_gap_gain_per_s2 * e + c.closing_speed_gain_per_s * dv,
                            c.avoid_gap_gain_per_s2 * e + c.avoid_speed_gain_per_s * dv)
        a_follow = np.where(e >= 0.0, np.maximum(a_follow, c.closing_decel_min_mps2), a_follow)
        # overtaking assist: outside the overtaking gap the reference is not held back (only collision avoidance acts)
        assist = ref_on & np.isfinite(self.ref_time_gap)
        a_follow = np.where(has_target & ~(assist & (e >= 0.0)), a_follow, np.inf)

        cap = self.accel_cap(v)
        jerk = np.full(self.n, c.jerk_max_mps3)
        # gentle, delayed re-acceleration after a lateral target loss
        holding = self.reacc & (self.t_since_loss < c.reacc_delay_s)
        a_cruise = np.where(holding, np.minimum(a_cruise, 0.0), a_cruise)
        cap = np.where(self.reacc, np.minimum(cap, c.reacc_accel_max_mps2), cap)
        jerk = np.where(self.reacc, np.minimum(jerk, c.reacc_jerk_max_mps3), jerk)

        if np.any(ref_on):
            on = ref_on
            L = self.ref_profile.shape[1]
            pos = np.clip(np.where(on, tau, 0.0), 0.0, 1.0) * (L - 1)
            i0 = np.minimum(pos.astype(int), L - 2)
            w = pos - i0
            rows = np.arange(self.n)
            ref = (1 - w) * self.ref_profile[rows, i0] + w * self.ref_profile[rows, i0 + 1]
            # the speed law still caps a reference: never above the set speed + the margin
            ceiling = c.cruise_gain_per_s * (v_set + c.reference_speed_margin_kmh / 3.6 - v)
            on = on & ~self.ref_keep_cruise
            a_cruise = np.where(on, np.minimum(ref, ceiling), a_cruise)
            cap = np.where(on, ISO_ACCEL_MAX_MPS2, cap)
            jerk = np.where(on, c.jerk_max_mps3, jerk)

        target = np.minimum(a_cruise, a_follow)
        self.following = has_target & (a_follow <= a_cruise)
        target = np.clip(target, c.decel_min_mps2, cap)
        # the gentle re-acceleration limits a rising request only where it accelerates; coming out of a
        # deceleration, and any falling request, keep the full jerk limit
        up = np.where(self.a_req < 0.0, c.jerk_max_mps3, jerk) * dt
        a = self.a_req + np.clip(target - self.a_req, -c.jerk_max_mps3 * dt, up)
        if active is not None:
            a = np.where(active, a, 0.0)
        self.a_req = a
        self.had_target = has_target.copy()
        return a
