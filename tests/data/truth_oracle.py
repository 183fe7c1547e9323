"""An independent oracle of the EventSet: contexts, context windows and profiles computed straight from the
twin's noise-free 100 Hz state, by code that shares nothing with the builder (no copacc import beyond
the data set's file layout: no sync, no ``events_from_frame``, no feature or profile function).

The builder works on noisy, jittered, multi-rate logs; this oracle reads the truth state and evaluates
each quantity at the annotated instants with plain linear interpolation. The two agree to sensor noise
only when the builder takes each quantity at the right time: :func:`time_shift_s` measures the time
offset between a built signal and the oracle's (a window placed one sample late shows as +20 ms).
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pandas as pd

#: the context window before t0 (s) and the ACC states in which the set speed is the target (the paper's
#: definitions, restated here on purpose: the oracle must not read them from the builder)
WINDOW_S = 5.0
ENGAGED = (2, 3, 4)
FEATURES = ("ego_speed", "rel_speed", "distance", "speed_deficit", "time_headway", "inverse_ttc",
            "std_steering", "std_long_jerk", "std_throttle", "max_abs_lat_jerk", "mean_target_accel")


@functools.lru_cache(maxsize=8)
def _state(path: str) -> pd.DataFrame:
    return pd.read_parquet(path)


@functools.lru_cache(maxsize=256)
def _col(path: str, col: str) -> np.ndarray:
    return _state(path)[col].to_numpy(float)


def truth_states(root: Path, trips: np.ndarray) -> dict[str, pd.DataFrame]:
    """The noise-free state of each trip (``truth/<trip>_state.parquet``; read once per process)."""
    return {t: _state(str(Path(root) / "truth" / f"{t}_state.parquet")) for t in np.unique(trips)}


def _at(st: pd.DataFrame, col: str, t: float | np.ndarray) -> np.ndarray:
    return np.interp(t, st["t"].to_numpy(float), st[col].to_numpy(float))


def slope(x: np.ndarray, dt: float, window_s: float = 0.5) -> np.ndarray:
    """dx/dt as the least-squares slope of a line over a centred window of ``window_s`` (odd sample count;
    NaN where the window runs off the ends). The paper's jerk is a local fit's derivative over 0.5 s."""
    h = int(round(window_s / dt)) // 2
    k = np.arange(-h, h + 1, dtype=float)
    out = np.full(len(x), np.nan)
    if len(x) > 2 * h:
        out[h:len(x) - h] = np.convolve(np.asarray(x, float), k[::-1] / (np.sum(k * k) * dt), mode="valid")
    return out


@functools.lru_cache(maxsize=8)
def _jerks(path: str) -> tuple[np.ndarray, np.ndarray]:
    """Longitudinal (of the IMU's acceleration) and lateral jerk of a whole trip, by :func:`slope`."""
    st = _state(path)
    dt = float(np.median(np.diff(st["t"].to_numpy(float))))
    return slope(st["accel_imu"].to_numpy(float), dt), slope(st["accel_lat"].to_numpy(float), dt)


def truth_context(path: str, t0: float) -> dict[str, float]:
    """The 11 features of one event at the annotated ``t0`` from the noise-free state file ``path`` (100 Hz)."""
    t = _col(path, "t")
    at = lambda c: float(np.interp(t0, t, _col(path, c)))
    v, rel, dist, vset = at("speed"), at("target_rel_speed"), at("target_distance"), at("acc_set_speed")
    state = int(round(float(_col(path, "acc_state")[int(np.argmin(np.abs(t - t0)))])))
    target = vset if (state in ENGAGED and vset > 0) else at("speed_limit")
    w = slice(int(np.searchsorted(t, t0 - WINDOW_S - 1e-9)), int(np.searchsorted(t, t0 + 1e-9, side="right")))
    jerk, lat_jerk = (j[w] for j in _jerks(path))
    return {"ego_speed": v, "rel_speed": rel, "distance": dist, "speed_deficit": target - v,
            "time_headway": dist / v, "inverse_ttc": max(-rel, 0.0) / dist,
            "std_steering": float(np.std(_col(path, "steering_angle")[w])), "std_long_jerk": float(np.std(jerk)),
            "std_throttle": float(np.std(_col(path, "throttle")[w])), "max_abs_lat_jerk": float(np.max(np.abs(lat_jerk))),
            "mean_target_accel": float(np.nanmean(_col(path, "target_accel")[w]))}


def truth_contexts(root: Path, trips: np.ndarray, t0: np.ndarray) -> np.ndarray:
    """(N, 11) contexts of the events (trip, annotated t0), in :data:`FEATURES` order."""
    path = lambda tr: str(Path(root) / "truth" / f"{tr}_state.parquet")
    return np.array([[truth_context(path(tr), float(a))[f] for f in FEATURES] for tr, a in zip(trips, t0)])


def truth_profiles(root: Path, trips: np.ndarray, t0: np.ndarray, t_end: np.ndarray, L: int) -> np.ndarray:
    """(N, L) longitudinal accelerations as the IMU measures them (grade included, no noise or bias) at L
    equally spaced instants of each annotated action window [t0, t_end]."""
    states = truth_states(root, trips)
    return np.stack([_at(states[tr], "accel_imu", a + np.linspace(0.0, 1.0, L) * (b - a))
                     for tr, a, b in zip(trips, t0, t_end)])


def truth_at(root: Path, trips: np.ndarray, times: np.ndarray, col: str) -> np.ndarray:
    """(N, M) the noise-free ``col`` of each event's trip at ``times`` (N, M) s."""
    states = truth_states(root, trips)
    return np.stack([_at(states[tr], col, ts) for tr, ts in zip(trips, times)])


def time_shift_s(built: np.ndarray, ref: np.ndarray, ref_rate: np.ndarray, per_row_offset: bool = True) -> float:
    """The time offset s (s) with ``built(t) ≈ ref(t + s) ≈ ref(t) + s · ref'(t)``, by least squares pooled
    over every sample (a constant offset per row removed first when ``per_row_offset``: the IMU's bias).

    ``ref_rate`` is dref/dt at the same samples (same shape). A built signal taken late has s > 0.
    """
    e = np.asarray(built, float) - np.asarray(ref, float)
    d = np.asarray(ref_rate, float)
    if per_row_offset and e.ndim == 2:
        e = e - e.mean(axis=1, keepdims=True)
        d = d - d.mean(axis=1, keepdims=True)
    return float(np.sum(e * d) / np.sum(d * d))
