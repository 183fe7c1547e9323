"""The personal driver: fleet sampling, car following (IIDM), overtaking intent and desired profile.

Examples
--------
>>> import numpy as np
>>> from copacc.data.twin.config import DriverConfig
>>> from copacc.data.twin.driver import choose_intent, desired_accel
>>> d = DriverConfig()
>>> choose_intent(np.array([0.1, 1.0, 1.4]), d).tolist()  # flying, moderate, aggressive
[0, 1, 2]
>>> round(float(desired_accel(np.array([2.0]), np.array([1.6]), np.array([2.0]))[0]), 3)
1.6
"""

from __future__ import annotations

import dataclasses

import numpy as np

from copacc.data.twin.config import INTENTS, DriverConfig, TwinConfig

__all__ = ["DriverParams", "sample_fleet", "idm_accel", "urgency", "choose_intent", "profile_parameters",
           "desired_accel", "profile_sustain"]

KMH = 1.0 / 3.6


class DriverParams:
    """Per-episode driver parameters: every field of :class:`DriverConfig` as an array over episodes.

    Scalar fields become arrays of shape ``(n,)``; per-intent mappings become mappings of such
    arrays; ``intent_thresholds`` becomes a list of two arrays. The simulator uses the same attribute
    names on a :class:`DriverConfig` (one driver) or on this (a fleet mixed in one batch).

    Examples
    --------
    >>> import numpy as np
    >>> p = DriverParams.stack([DriverConfig(), DriverConfig(trigger_ttc_s=6.0)], np.array([0, 1, 1]))
    >>> p.trigger_ttc_s.tolist()
    [4.0, 6.0, 6.0]
    """

    def __init__(self, **fields: object) -> None:
        self.__dict__.update(fields)

    @classmethod
    def stack(cls, drivers: list[DriverConfig], index: np.ndarray) -> DriverParams:
        """Parameters of ``drivers[index[i]]`` for each episode ``i``."""
        out: dict[str, object] = {}
        for f in dataclasses.fields(DriverConfig):
            vals = [getattr(d, f.name) for d in drivers]
            if isinstance(vals[0], dict):
                out[f.name] = {k: np.array([v[k] for v in vals], float)[index] for k in vals[0]}
            elif isinstance(vals[0], (list, tuple)):
                out[f.name] = [np.array([v[j] for v in vals], float)[index] for j in range(len(vals[0]))]
            else:
                out[f.name] = np.array(vals, float)[index]
        return cls(**out)


def _pick(per_intent: dict, intent: np.ndarray) -> np.ndarray:
    """Value of a per-intent parameter for each episode's intent (scalar or per-episode mapping)."""
    arr = np.array([per_intent[k] for k in INTENTS])
    return arr[intent] if arr.ndim == 1 else arr[intent, np.arange(arr.shape[1])]


def sample_fleet(cfg: TwinConfig, rng: np.random.Generator) -> list[DriverConfig]:
    """Personal parameter sets for ``cfg.n_drivers`` drivers.

    Driver 0 is ``cfg.driver`` itself; the others vary its personal parameters by the relative
    ``cfg.driver_spread`` (log-normal for positive quantities, normal for the speed offset), clipped to
    the valid ranges. Every returned config is validated.
    """
    base = cfg.driver
    out = [base]
    s = cfg.driver_spread
    for _ in range(1, cfg.n_drivers):
        def ln(x: float, lo: float, hi: float) -> float:
            return float(np.clip(x * np.exp(rng.normal(0.0, s)), lo, hi))
        amp = {k: ln(v, 0.0, 4.0) for k, v in base.profile_amplitude_mps2.items()}
        amp = dict(zip(INTENTS, sorted(amp.values())))  # keep the intents ordered by level
        d = dataclasses.replace(
            base,
            desired_speed_offset_kmh=float(np.clip(base.desired_speed_offset_kmh + rng.normal(0, 60 * s),
                                                   -25.0, 10.0)),
            follow_time_gap_s=ln(base.follow_time_gap_s, 0.6, 3.5),
            trigger_time_gap_s=ln(base.trigger_time_gap_s, 1.2, 6.0),
            trigger_ttc_s=ln(base.trigger_ttc_s, 2.0, 20.0),
            lane_change_mean_s=ln(base.lane_change_mean_s, base.lane_change_min_s, base.lane_change_max_s),
            override_tolerance_mps2=ln(base.override_tolerance_mps2, 0.05, 1.5),
            profile_amplitude_mps2=amp,
            profile_peak_time_s={k: ln(v, 0.5, 10.0) for k, v in base.profile_peak_time_s.items()},
            intent_deficit_ref_kmh=ln(base.intent_deficit_ref_kmh, 5.0, 60.0),
        )
        d.validate(f"twin.driver[fleet driver {len(out)}]")
        out.append(d)
    return out


def idm_accel(v: np.ndarray, v0: np.ndarray, gap: np.ndarray, dv_closing: np.ndarray, d: DriverConfig | DriverParams,
              interact: np.ndarray, time_gap_s: np.ndarray | float | None = None) -> np.ndarray:
    """Improved Intelligent Driver Model (IIDM) acceleration (m/s²).

    Treiber & Kesting (2013, *Traffic Flow Dynamics*, sec. 11.3.5): with ``z = s* / s``,
    ``s* = s0 + v T + v dv / (2 sqrt(a_max b))`` and the free-road acceleration
    ``a_free = a_max [1 - (v / v0)^4]``, the acceleration is ``a_max (1 - z^2)`` when ``z >= 1`` and
    ``a_free (1 - z^(2 a_max / a_free))`` when ``z < 1`` (for ``v <= v0``). Unlike the plain IDM, whose
    equilibrium gap grows as ``s* / sqrt(1 - (v/v0)^4)`` near the desired speed (time gaps of 2–3 s at
    highway speed), the IIDM follows at the gap ``s0 + v T`` itself. Above the desired speed it
    brakes gently towards it. The interaction applies only where ``interact`` is true (free road
    elsewhere). ``dv_closing`` is ego speed minus lead speed; ``time_gap_s`` overrides ``T``.
    """
    a_max, b = d.idm_accel_max_mps2, d.idm_decel_comfort_mps2
    T = d.follow_time_gap_s if time_gap_s is None else time_gap_s
    ratio = v / v0
    free = np.where(ratio <= 1.0, a_max * (1.0 - ratio ** 4), -b * (1.0 - ratio ** (-a_max * 4.0 / b)))
    s_star = d.idm_standstill_gap_m + np.maximum(0.0, v * T + v * dv_closing / (2.0 * np.sqrt(a_max * b)))
    z = s_star / np.maximum(gap, 0.5)
    z = np.where(np.isfinite(z), z, 0.0)
    safe_free = np.maximum(free, 1e-3)
    below = np.where(z >= 1.0, a_max * (1.0 - z * z), safe_free * (1.0 - z ** np.minimum(2.0 * a_max / safe_free, 50.0)))
    above = np.where(z >= 1.0, free + a_max * (1.0 - z * z), free)
    inter = np.where(ratio <= 1.0, below, above)
    return np.where(interact, inter, free)


def urgency(deficit_kmh: np.ndarray, thw_s: np.ndarray, eps: np.ndarray, d: DriverConfig | DriverParams,
            latent: np.ndarray | float = 0.0) -> np.ndarray:
    """Urgency score of an overtake at t0 (dimensionless; see :class:`DriverConfig`).

    ``eps`` is the small decision noise, ``latent`` the latent urgency no context feature reveals.
    """
    close = np.clip(1.0 - thw_s / d.intent_thw_ref_s, 0.0, 1.0)
    return np.maximum(deficit_kmh, 0.0) / d.intent_deficit_ref_kmh + d.intent_gap_weight * close + eps + latent


def choose_intent(u: np.ndarray, d: DriverConfig | DriverParams) -> np.ndarray:
    """Intent code per episode: 0 flying, 1 moderate, 2 aggressive (see :data:`INTENTS`)."""
    lo, hi = d.intent_thresholds
    return np.where(u >= hi, 2, np.where(u >= lo, 1, 0))  # lo/hi: scalars or (n,) arrays


def profile_parameters(intent: np.ndarray, u: np.ndarray, z_amp: np.ndarray, z_tp: np.ndarray,
                       d: DriverConfig | DriverParams) -> tuple[np.ndarray, np.ndarray]:
    """Peak amplitude ``A`` (m/s²) and peak time ``t_p`` (s) of the desired profile.

    Within an intent, ``A`` grows linearly with the urgency above the intent's lower threshold
    (``amplitude_context_gain`` per unit of urgency), times a log-normal per-event factor.
    """
    amp = _pick(d.profile_amplitude_mps2, intent)
    tp = _pick(d.profile_peak_time_s, intent)
    lo, hi = d.intent_thresholds
    u_ref = np.where(intent == 2, hi, np.where(intent == 1, lo, 0.0))
    ctx = np.clip(1.0 + d.amplitude_context_gain * (u - u_ref), 0.3, 2.5)
    return amp * ctx * np.exp(d.amplitude_noise * z_amp), tp * np.exp(d.peak_time_noise * z_tp)


def profile_sustain(intent: np.ndarray, d: DriverConfig | DriverParams) -> np.ndarray:
    """Plateau fraction of the desired profile after its peak, per episode's intent."""
    return _pick(d.profile_sustain, intent)


def desired_accel(t_rel_s: np.ndarray, amp: np.ndarray, t_peak: np.ndarray,
                  sustain: np.ndarray | float = 0.0) -> np.ndarray:
    """Desired acceleration for ``t >= 0`` (0 before), m/s².

    ``A x exp(1 - x)`` with ``x = t / t_p`` up to the peak; after it ``A (s + (1 - s) x exp(1 - x))``,
    a decay towards the plateau ``s A`` (``sustain``; 0 gives the plain bump).
    """
    x = np.maximum(t_rel_s, 0.0) / t_peak
    bump = x * np.exp(1.0 - x)
    return amp * np.where(x <= 1.0, bump, sustain + (1.0 - sustain) * bump)
