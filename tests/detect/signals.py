"""Constructed trip frames with known answers for the detector tests (quintic lane changes, a lead)."""

from __future__ import annotations

import numpy as np

__all__ = ["W", "frame", "quintic"]

W = 3.5


def quintic(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0, 1)
    return s ** 3 * (10 - 15 * s + 6 * s ** 2)


def frame(passes: list[tuple[float, float]], duration: float = 120.0, lc_s: float = 5.0, target: bool = True,
          dropout: tuple[float, float] | None = None, rate: float = 50.0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Ego at 30 m/s; for each (t0, t_end) a quintic lane change left at t0 and back at t_end."""
    t = np.arange(0, duration, 1 / rate)
    y = np.zeros_like(t)
    for a, b in passes:
        y += W * (quintic((t - a) / lc_s) - quintic((t - b) / lc_s))
    v = np.full_like(t, 30.0)
    ay = np.gradient(np.gradient(y, t), t)
    lane = np.floor((y + W / 2) / W)
    tv = np.zeros_like(t)
    dist = np.full_like(t, np.nan)
    if target:
        for a, _ in passes:                      # a slower car ahead before each pass, lost when leaving the lane
            m = (t > a - 15) & (t < a) | ((t >= a) & (y < 1.2) & (t < a + lc_s))
            tv[m] = 1
            dist[m] = 40 + 2.0 * (a - t[m]).clip(0)
    data = {"speed": v, "lane_id": lane, "lane_offset": y - lane * W, "yaw_rate": ay / v,
            "target_valid": tv, "target_distance": dist,
            "turn_signal": np.where(np.any([(t > a - 1.5) & (t < a + lc_s) for a, _ in passes], axis=0), 1.0, 0.0)
            if passes else np.zeros_like(t)}
    if dropout is not None:
        m = (t >= dropout[0]) & (t < dropout[1])
        data["lane_id"][m] = np.nan
        data["lane_offset"][m] = np.nan
    return t, data
