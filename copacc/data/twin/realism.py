"""Realism report of a twin data set: the logged quantities that real ACC and human driving data pin down.

Measured from the *logs* (what a car's logger wrote), through copacc's own ingest path, with the
processing of the reference data sets (OpenACC's platoon runs: 10 Hz speed, 1 s moving average):

* every trip is synchronised to a **10 Hz** grid (``copacc.data.ingest.sync``); the speed is
  smoothed by a centred **1 s moving average**; acceleration and jerk are its first and second
  numerical derivatives (``np.gradient``);
* **following** samples: a radar target in the ego lane (``target_valid``), the ego in the right
  lane (``lane_id == 0``) without a turn signal, smoothed speed above 15 m/s, time headway
  (``target_distance / speed``) at most 6 s; ACC following additionally needs the ACC in its
  following state (``acc_state == 3``, ACC trips), human following a manual trip;
* headway percentiles p5 / p50 / p95, acceleration p1 / p99 and |jerk| p99 over those samples;
* lane-change durations from the camera's lateral position (the lane detector's minimum-jerk fit,
  every lane change of every trip, overtakes or not);
* throttle onset and release rates of the overrides in shared trips (50 Hz throttle: the mean rate
  over the 0.5 s after the pedal leaves 0 and the 0.5 s before it is back at 0) and the share of
  releases within 0.5 s of the annotated end of the passing phase.

:func:`realism_table` puts the numbers beside reference values and bands from a config
(``conf/realism/default.yaml``), each with its source.

Examples
--------
>>> import numpy as np
>>> moving_average(np.array([0.0, 0.0, 3.0, 0.0, 0.0]), 3).tolist()
[0.0, 1.0, 1.0, 1.0, 0.0]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["RATE_HZ", "SMOOTH_S", "moving_average", "following_samples", "measure_dataset", "realism_table"]

RATE_HZ = 10.0
SMOOTH_S = 1.0
_MIN_SPEED_MPS = 15.0
_MAX_HEADWAY_S = 6.0


def moving_average(x: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (shorter at the ends), NaN-aware."""
    ok = np.isfinite(x)
    k = np.ones(n)
    num = np.convolve(np.where(ok, x, 0.0), k, mode="same")
    den = np.convolve(ok.astype(float), k, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / den, np.nan)


def following_samples(t: np.ndarray, data: dict[str, np.ndarray], trip_type: str) -> dict[str, np.ndarray]:
    """Headway, acceleration and jerk of one trip's following samples (10 Hz grid ``t``).

    Returns ``acc`` and ``human`` entries (empty for the other trip type), each a dict of
    ``headway_s``, ``accel_mps2``, ``jerk_mps3`` arrays, and ``speed_mps`` (all samples, smoothed).
    """
    dt = float(np.median(np.diff(t)))
    v = moving_average(data["speed"], max(1, int(round(SMOOTH_S / dt))))
    a = np.gradient(v, dt)
    j = np.gradient(a, dt)
    with np.errstate(invalid="ignore", divide="ignore"):
        thw = data["target_distance"] / v
    base = (np.nan_to_num(data["target_valid"]) > 0.5) & (np.nan_to_num(data["lane_id"], nan=-1) == 0) & \
        (np.nan_to_num(data["turn_signal"]) == 0) & (v > _MIN_SPEED_MPS) & np.isfinite(thw) & (thw <= _MAX_HEADWAY_S) & \
        np.isfinite(a) & np.isfinite(j)
    state = np.nan_to_num(data["acc_state"], nan=-1)
    masks = {"acc": base & (state == 3) & (trip_type != "manual"), "human": base & (trip_type == "manual")}
    out: dict[str, Any] = {"speed_mps": v[np.isfinite(v)]}
    for k, m in masks.items():
        out[k] = {"headway_s": thw[m], "accel_mps2": a[m], "jerk_mps3": j[m]}
    return out


def _override_pedal(t: np.ndarray, thr: np.ndarray, t_end_ann: np.ndarray) -> dict[str, list[float]]:
    """Onset and release rates (%/s) of every throttle press, and the release distance to t_end (s)."""
    pressed = np.nan_to_num(thr) > 0.0
    edges = np.flatnonzero(np.diff(pressed.astype(int)))
    on = edges[pressed[edges + 1]] + 1
    off = edges[~pressed[edges + 1]] + 1
    dt = float(np.median(np.diff(t)))
    w = int(round(0.5 / dt))
    res: dict[str, list[float]] = {"onset": [], "release": [], "to_t_end": []}
    for k in on:
        if k + w < len(thr):
            res["onset"].append(float(thr[k + w]) / 0.5)
    for k in off:
        if k - w >= 0:
            res["release"].append(float(thr[k - w]) / 0.5)
            if len(t_end_ann):
                res["to_t_end"].append(float(np.min(np.abs(t_end_ann - t[k]))))
    return res


def measure_dataset(root: Path, progress: bool = False) -> dict[str, float]:
    """The report's numbers for the twin data set at ``root`` (see the module docstring)."""
    from tqdm.auto import tqdm

    from copacc.data.build import BuildConfig, read_log
    from copacc.data.ingest.sync import synchronise
    from copacc.detect.lane import LaneDetector

    root = Path(root)
    trips = pd.read_csv(root / "trips.csv")
    ann = pd.read_csv(root / "annotations.csv")
    pool: dict[str, list[np.ndarray]] = {f"{g}_{q}": [] for g in ("acc", "human")
                                         for q in ("headway_s", "accel_mps2", "jerk_mps3")}
    speeds, lc, pedal = [], [], {"onset": [], "release": [], "to_t_end": []}
    for _, tr in tqdm(list(trips.iterrows()), desc="realism: trips", unit="trip", disable=not progress):
        path = root / "logs" / f"{tr['trip']}.parquet"
        raw = read_log(path, None, BuildConfig())
        sf = synchronise(raw, RATE_HZ)
        fs = following_samples(sf.t, sf.data, tr["trip_type"])
        speeds.append(fs["speed_mps"])
        for g in ("acc", "human"):
            for q, arr in fs[g].items():
                pool[f"{g}_{q}"].append(arr)
        det = LaneDetector()
        y, _ = det.lateral_position(sf.t, sf.data)
        lc += [c.duration for c in det._changes(sf.t, y)]
        if tr["trip_type"] == "shared":
            fine = synchronise(raw, 50.0)
            t_end = ann.loc[ann["trip"] == tr["trip"], "t_end"].to_numpy(float)
            for k, vals in _override_pedal(fine.t, fine.data["throttle"], t_end).items():
                pedal[k] += vals
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in pool.items()}
    sp = np.concatenate(speeds) if speeds else np.zeros(0)

    def pct(x: np.ndarray, q: float) -> float:
        return float(np.percentile(x, q)) if len(x) else float("nan")

    out: dict[str, float] = {}
    for g in ("acc", "human"):
        h, a, j = cat[f"{g}_headway_s"], cat[f"{g}_accel_mps2"], cat[f"{g}_jerk_mps3"]
        out[f"{g}_following_s"] = len(h) / RATE_HZ
        for q in (5, 50, 95):
            out[f"{g}_headway_p{q}_s"] = pct(h, q)
        out[f"{g}_accel_p1_mps2"] = pct(a, 1)
        out[f"{g}_accel_p99_mps2"] = pct(a, 99)
        out[f"{g}_abs_jerk_p99_mps3"] = pct(np.abs(j), 99)
    out["speed_p1_mps"], out["speed_p99_mps"] = pct(sp, 1), pct(sp, 99)
    lc_arr = np.asarray(lc)
    out["lane_change_mean_s"] = float(lc_arr.mean()) if len(lc_arr) else float("nan")
    out["lane_change_sd_s"] = float(lc_arr.std(ddof=1)) if len(lc_arr) > 1 else float("nan")
    out["lane_change_p5_s"], out["lane_change_p95_s"] = pct(lc_arr, 5), pct(lc_arr, 95)
    out["throttle_onset_rate_p50_pct_s"] = pct(np.asarray(pedal["onset"]), 50)
    out["throttle_release_rate_p50_pct_s"] = pct(np.asarray(pedal["release"]), 50)
    te = np.asarray(pedal["to_t_end"])
    out["release_at_t_end_share"] = float(np.mean(te <= 0.5)) if len(te) else float("nan")
    out["n_overrides"] = float(len(pedal["onset"]))
    return out


def realism_table(measured: dict[str, float], refs: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """One row per reference quantity: the twin's value, the reference, the band and the verdict.

    ``refs`` maps a key of ``measured`` to ``{label, unit, reference, band, source}`` (``band``:
    ``[low, high]`` with ``null`` for an open end, or absent).
    """
    rows = []
    for key, ref in refs.items():
        val = measured.get(key, float("nan"))
        band = ref.get("band")
        if band is None:
            verdict = ""
        else:
            lo = -np.inf if band[0] is None else band[0]
            hi = np.inf if band[1] is None else band[1]
            verdict = "in band" if lo <= val <= hi else "OUT OF BAND"
        band_s = "" if band is None else f"{'' if band[0] is None else band[0]}–{'' if band[1] is None else band[1]}"
        rows.append({"quantity": ref["label"], "unit": ref.get("unit", ""), "twin": round(val, 3),
                     "reference": str(ref.get("reference", "")), "band": band_s, "verdict": verdict,
                     "source": ref.get("source", "")})
    return pd.DataFrame(rows)
