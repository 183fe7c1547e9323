"""Overtake detectors: rule-based, from the lane channel or from vehicle kinematics alone.

Both detectors read a synchronised frame (:class:`copacc.data.ingest.sync.SyncFrame`) and return
events in the annotation format (``t0``, ``t_end``, plus ``direction``, ``confidence``,
``lane_change_s`` and ``t_end_rule``); every lane change they found is in ``lane_changes_``:

1. **Lateral position** ``y(t)`` of the ego relative to its starting lane:
   :class:`LaneDetector` uses the camera, ``y = lane_id * lane_width_m + lane_offset`` (both
   channels are needed: the lane index gives the lane, the offset the motion within it; a
   ``lane_id`` that never changes in a log is logged as a warning naming the file — a wrongly
   mapped channel otherwise yields no overtake without a word);
   :class:`KinematicDetector` needs no lane channel: lateral velocity ``v * psi`` with ``psi`` the
   integrated ``yaw_rate`` *relative to the road*, integrated to a lateral displacement (which drifts
   slowly; only its changes over ``max_change_s`` are used). The road's own yaw rate ``v * kappa``
   is removed first: from the map's ``road_curvature`` where the log has it, then the running median
   of what remains over ``curvature_window_s`` (a curve's yaw rate is piecewise linear in time, which
   a median filter keeps; a lane change's is a short two-signed pulse, which it drops); the heading
   is then high-passed by its running median over ``highpass_s`` (drift, yaw-rate bias). Without this, curve entries and
   exits leave heading residue that looks like lane changes.
2. **Lane changes**: peaks of the displacement over a window of ``max_change_s``,
   ``D(t) = y(t + h) - y(t - h)`` with ``h = max_change_s / 2``, larger than ``min_shift_frac`` of a
   lane width (levels before and after: medians over ``level_s``).
   The *start of the lateral motion* is estimated by fitting the minimum-jerk (quintic) lane-change
   shape to the times ``y`` crosses 20 % and 50 % of the shift: with ``s20 = 0.3266`` (quintic at
   20 %), ``T = (t50 - t20) / (0.5 - s20)`` and ``start = t20 - s20 * T``.
   A change whose fitted duration ``T`` is outside ``[min_change_s, max_change_s]`` is rejected (a
   slow heading drift of the kinematic estimate fits as a 15-25 s "lane change"; a step of a
   mis-mapped lane channel as a sub-second one), as is a change touching a lane-channel drop-out too
   long to bridge. Rejected changes stay in ``lane_changes_`` with the reason; they pair with nothing.
3. **Overtakes**: a change to the left (``direction = "left"``) with a radar target in the ego lane
   within ``target_window_s`` before the start (a vehicle to pass, closer than ``target_range_m``);
   ``t0`` = start of the change out. The lead's speed is held at the last radar sample ``k`` before
   the change (``speed + target_rel_speed``; without ``target_rel_speed``, from the slope of
   ``target_distance`` over the samples seen); the *ground gained* on it from ``k`` is
   ``G(t) = integral (speed - v_lead) dt``.

   a. **With a return** — the next lane change is to the right, within ``max_pass_s`` of the
      change out: ``t_end`` = start of the return (``t_end_rule = "return"``), provided the ego
      passes the lead: with ``min_gain_frac > 0`` and a ``target_rel_speed`` channel,
      ``G(return) >= min_gain_frac * gap`` (``gap`` = ``target_distance`` at ``k``) — a lane change
      to make room for merging traffic, with a vehicle ahead that is not slower, passes nobody.
   b. **Without a return** — the ego stays in the passing lane (no lane change back within
      ``max_pass_s``, or the next change is another one to the left, or the log ends): the event
      ends at the *pass itself*, the first time ``G(t) >= gap + pass_margin_m`` (the lead has
      fallen behind: the default 20 m is two car lengths — the ego's rear level with the lead's
      front — plus ~11 m of clearance, about where a driver who returns starts the return; the
      radar cannot follow the lead once the ego has left its lane, so its position is dead-reckoned),
      which must come before the next lane change, within ``max_pass_s`` and inside the log
      (``t_end_rule = "pass"``). No such time: no event (the lead was not passed). Where a return
      exists, rule (a) alone decides: the no-return rule never changes an event that has one.

   A lane change with no vehicle ahead is not an overtake; two overtakes in a row are two events.
4. **Confidence**: 1.0, times 0.8 without a left turn signal around t0 (when the log has one), times
   0.7 when lane-channel drop-outs were bridged (:class:`LaneDetector` bridges drop-outs up to
   ``max_dropout_s`` by linear interpolation; a lane change inside a longer drop-out is not detected
   and the drop-out is listed in ``report_``).

Attributes set by ``detect``
----------------------------
``lane_changes_`` : DataFrame
    Every lane change found in the trip, one row each: ``trip``, ``change`` (1, 2, ... in time),
    ``t_start`` (fitted start of the lateral motion, s), ``t_end`` (``t_start + duration_s``),
    ``duration_s`` (fitted quintic duration), ``direction`` (``left`` / ``right``), ``shift_m``
    (lateral shift, left positive), ``used_in_event`` (the event it belongs to, empty if none),
    ``role`` (``out`` / ``return`` / empty) and ``rejected`` (empty, or why the change was left out).
``report_`` : list of (float, float)
    Lane-channel drop-outs too long to bridge (:class:`LaneDetector`; empty for the kinematic one).

Examples
--------
>>> d = LaneDetector()
>>> d.required_channels()
('speed', 'lane_id', 'lane_offset', 'target_valid', 'target_distance')
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.ndimage import median_filter, uniform_filter1d

__all__ = ["DetectorError", "LaneDetector", "KinematicDetector", "S20", "lane_change_start", "LANE_CHANGE_COLUMNS",
           "EVENT_COLUMNS"]

_log = logging.getLogger(__name__)

#: Normalised time at which the quintic 10 s^3 - 15 s^4 + 6 s^5 reaches 0.2.
S20 = 0.32660
#: Columns of ``lane_changes_`` (and of ``lane_changes.csv`` written by the detect app).
LANE_CHANGE_COLUMNS: tuple[str, ...] = ("trip", "change", "t_start", "t_end", "duration_s", "direction", "shift_m",
                                        "used_in_event", "role", "rejected")
#: Columns of the events ``detect`` returns (annotation format plus what the detector knows).
EVENT_COLUMNS: tuple[str, ...] = ("trip", "event", "t0", "t_end", "direction", "confidence", "lane_change_s",
                                  "t_end_rule")


class DetectorError(ValueError):
    """A frame the detector cannot work on (names what is missing)."""


def lane_change_start(t: np.ndarray, y: np.ndarray, k_from: int, k_to: int, y_from: float,
                      y_to: float) -> tuple[float, float]:
    """Start time and duration of a lane change between samples ``k_from`` and ``k_to`` (quintic fit)."""
    seg_t, seg_y = t[k_from:k_to + 1], y[k_from:k_to + 1]
    frac = (seg_y - y_from) / (y_to - y_from)
    i20 = int(np.argmax(frac >= 0.2))
    i50 = int(np.argmax(frac >= 0.5))
    def cross(i: int, level: float) -> float:
        if i == 0:
            return float(seg_t[0])
        f0, f1 = frac[i - 1], frac[i]
        return float(seg_t[i - 1] + (level - f0) / (f1 - f0) * (seg_t[i] - seg_t[i - 1]))
    t20, t50 = cross(i20, 0.2), cross(i50, 0.5)
    T = max((t50 - t20) / (0.5 - S20), 0.5)
    return t20 - S20 * T, T


@dataclass
class _Change:
    k_cross: int
    start: float
    duration: float
    shift: float
    rejected: str = ""
    event: int | None = None
    role: str = ""


class _BaseDetector:
    """Shared logic: lane changes from a lateral position, pairing into overtakes."""

    def __init__(self, lane_width_m: float, min_shift_frac: float, max_change_s: float, level_s: float,
                 max_pass_s: float, target_window_s: float, target_range_m: float, min_gain_frac: float,
                 min_change_s: float, pass_margin_m: float) -> None:
        self.min_gain_frac = min_gain_frac
        self.lane_width_m = lane_width_m
        self.min_shift_frac = min_shift_frac
        self.max_change_s = max_change_s
        self.level_s = level_s
        self.max_pass_s = max_pass_s
        self.target_window_s = target_window_s
        self.target_range_m = target_range_m
        self.min_change_s = min_change_s
        self.pass_margin_m = pass_margin_m

    def required_channels(self) -> tuple[str, ...]:
        raise NotImplementedError

    def _check(self, data: dict[str, np.ndarray], source: str) -> None:
        if not self.min_change_s < self.max_change_s:
            raise DetectorError(f"{type(self).__name__}: min_change_s = {self.min_change_s} must be below "
                                f"max_change_s = {self.max_change_s} (s)")
        missing = [c for c in self.required_channels() if c not in data]
        if missing:
            raise DetectorError(f"{source}: {type(self).__name__} needs channel(s) {missing} "
                                f"(has {sorted(data)}); {self._hint(missing)}")

    def _hint(self, missing: list[str]) -> str:
        return "map them in the channel map"

    def _diagnose(self, t: np.ndarray, data: dict[str, np.ndarray], trip: str, source: str) -> None:
        """Warnings about a frame the detector can work on but that looks wrong (none by default)."""

    def lateral_position(self, t: np.ndarray, data: dict[str, np.ndarray]) -> tuple[np.ndarray, list[tuple[float, float]]]:
        raise NotImplementedError

    def _passes(self, t: np.ndarray, data: dict[str, np.ndarray], k: int, t_back: float) -> bool:
        """Did the ego gain ``min_gain_frac`` of the gap on the target seen at sample ``k`` by ``t_back``?"""
        if self.min_gain_frac <= 0 or "target_rel_speed" not in data or not np.isfinite(data["target_rel_speed"][k]):
            return True
        v = np.nan_to_num(data["speed"])
        v_target = v[k] + float(data["target_rel_speed"][k])
        kb = int(np.searchsorted(t, t_back))
        dt = float(np.median(np.diff(t)))
        gain = float(np.sum(v[k:kb] - v_target)) * dt
        return gain >= self.min_gain_frac * float(data["target_distance"][k])

    def _pass_time(self, t: np.ndarray, data: dict[str, np.ndarray], seen: np.ndarray, t_limit: float) -> float | None:
        """When the ego has passed the lead seen last at ``seen`` (boolean mask over ``t``): the first time
        the ground gained on it reaches its gap plus ``pass_margin_m``, before ``t_limit``; None if never.

        The lead's speed is held at its last radar sample: ``speed + target_rel_speed`` there, or, without
        ``target_rel_speed``, the speed minus the closing rate fitted to ``target_distance`` over ``seen``.
        """
        idx = np.flatnonzero(seen)
        k = int(idx[-1])
        v = np.nan_to_num(data["speed"])
        rel = float(data["target_rel_speed"][k]) if "target_rel_speed" in data else np.nan
        if not np.isfinite(rel):
            dist = data["target_distance"][idx]
            ok = np.isfinite(dist)
            if ok.sum() < 2 or np.ptp(t[idx][ok]) < 0.5:
                return None
            rel = float(np.polyfit(t[idx][ok], dist[ok], 1)[0])
        gap = float(data["target_distance"][k])
        kl = int(np.searchsorted(t, t_limit, side="right"))
        dt = float(np.median(np.diff(t)))
        gain = np.cumsum(v[k:kl] - (v[k] + rel)) * dt
        hit = np.flatnonzero(gain >= gap + self.pass_margin_m)
        return float(t[k + hit[0]]) if hit.size else None

    def _changes(self, t: np.ndarray, y: np.ndarray) -> list[_Change]:
        """Lane changes: peaks of the displacement over a ``max_change_s`` window, ``D(t) = y(t+h) - y(t-h)``."""
        from scipy.signal import find_peaks

        dt = float(np.median(np.diff(t)))
        W = self.lane_width_m
        h = max(1, int(round(self.max_change_s / 2 / dt)))
        nl = max(1, int(round(self.level_s / dt)))
        D = np.full(len(y), 0.0)
        D[h:-h] = y[2 * h:] - y[:-2 * h]
        out = []
        for sign in (1.0, -1.0):
            peaks, _ = find_peaks(sign * D, height=self.min_shift_frac * W, distance=2 * h)
            for k in peaks:
                a, b = k - h, k + h
                y_from = float(np.median(y[max(0, a - nl):a + 1]))
                y_to = float(np.median(y[b:min(len(y), b + nl + 1)]))
                if abs(y_to - y_from) < self.min_shift_frac * W:
                    continue
                start, dur = lane_change_start(t, y, a, b, y_from, y_to)
                out.append(_Change(int(k), start, dur, y_to - y_from))
        out.sort(key=lambda c: c.k_cross)
        return out

    def _reject(self, changes: list[_Change]) -> None:
        """Mark the changes that cannot be used: fitted duration out of range, inside a long drop-out."""
        long_gaps = getattr(self, "report_", [])
        for c in changes:
            if c.duration < self.min_change_s:
                c.rejected = f"fitted duration {c.duration:.2f} s < min_change_s = {self.min_change_s:g} s"
            elif c.duration > self.max_change_s:
                c.rejected = f"fitted duration {c.duration:.2f} s > max_change_s = {self.max_change_s:g} s"
            else:
                # a lane change that touches a drop-out too long to bridge cannot be located (the
                # drop-out is listed in report_)
                gap = next(((a, b) for a, b in long_gaps if a - 1.0 < c.start + c.duration and b + 1.0 > c.start),
                           None)
                if gap is not None:
                    c.rejected = f"touches a lane-channel drop-out [{gap[0]:.2f}, {gap[1]:.2f}] s too long to bridge"

    def detect(self, t: np.ndarray, data: dict[str, np.ndarray], trip: str = "", source: str = "frame") -> pd.DataFrame:
        """Overtakes in one synchronised trip (see the module docstring for the rules).

        Parameters
        ----------
        t : ndarray
            The time grid (s), uniform.
        data : dict of str to ndarray
            Canonical channels on ``t`` (at least :meth:`required_channels`).
        trip : str
            Trip name written into the rows.
        source : str
            The file (or other origin) the frame came from, for errors and warnings.

        Returns
        -------
        DataFrame
            One row per overtake, columns :data:`EVENT_COLUMNS`. Sets ``lane_changes_`` (every lane
            change found, :data:`LANE_CHANGE_COLUMNS`), ``changes_`` (the usable ones) and ``report_``.

        Raises
        ------
        DetectorError
            A channel the detector needs is missing, or has no finite sample.
        """
        self._check(data, source)
        self._diagnose(t, data, trip, source)
        y, bridged = self.lateral_position(t, data)
        found = self._changes(t, y)
        self._reject(found)
        changes = [c for c in found if not c.rejected]
        self.changes_ = changes
        rows = []
        i = 0
        tv = np.nan_to_num(data["target_valid"]) > 0.5
        dist = data["target_distance"]
        while i < len(changes):
            c = changes[i]
            if c.shift <= 0:
                i += 1
                continue
            back = next((d for d in changes[i + 1:] if d.shift < 0), None)
            nxt_left = next((j for j, d in enumerate(changes[i + 1:], i + 1) if d.shift > 0), None)
            returns = not (back is None or (nxt_left is not None and changes[nxt_left].k_cross < back.k_cross)
                           or back.start - c.start > self.max_pass_s)
            pre = (t >= c.start - self.target_window_s) & (t <= c.start + 0.5)
            seen = pre & tv & (np.nan_to_num(dist, nan=np.inf) < self.target_range_m)
            if returns:
                i = changes.index(back) + 1
                if not seen.any() or not self._passes(t, data, int(np.flatnonzero(seen)[-1]), back.start):
                    continue
                t_end, rule = back.start, "return"
            else:                                 # stays in the passing lane: the event ends at the pass
                i += 1
                if not seen.any():
                    continue
                limit = min(c.start + self.max_pass_s, changes[i].start if i < len(changes) else float(t[-1]))
                t_pass = self._pass_time(t, data, seen, limit)
                if t_pass is None:
                    continue
                t_end, rule, back = t_pass, "pass", None
            conf = 1.0
            if "turn_signal" in data:
                around = (t >= c.start - 3.0) & (t <= c.start + 2.0)
                if not (np.nan_to_num(data["turn_signal"][around]) == 1).any():
                    conf *= 0.8
            if any(a < t_end and b > c.start for a, b in bridged):
                conf *= 0.7
            ev = len(rows) + 1
            c.event, c.role = ev, "out"
            if back is not None:
                back.event, back.role = ev, "return"
            rows.append({"trip": trip, "t0": round(c.start, 2), "t_end": round(t_end, 2),
                         "direction": "left", "confidence": round(conf, 2),
                         "lane_change_s": round(c.duration, 2), "t_end_rule": rule})
        self.lane_changes_ = self._table(found, trip)
        df = pd.DataFrame(rows, columns=[c for c in EVENT_COLUMNS if c != "event"])
        df.insert(1, "event", np.arange(1, len(df) + 1))
        return df

    @staticmethod
    def _table(found: list[_Change], trip: str) -> pd.DataFrame:
        """``lane_changes_``: every change found, in time order (see the module docstring)."""
        rows = [{"trip": trip, "change": n, "t_start": round(c.start, 2), "t_end": round(c.start + c.duration, 2),
                 "duration_s": round(c.duration, 2), "direction": "left" if c.shift > 0 else "right",
                 "shift_m": round(c.shift, 2), "used_in_event": c.event, "role": c.role, "rejected": c.rejected}
                for n, c in enumerate(found, 1)]
        df = pd.DataFrame(rows, columns=list(LANE_CHANGE_COLUMNS))
        df["used_in_event"] = df["used_in_event"].astype("Int64")
        return df


class LaneDetector(_BaseDetector):
    """Rule-based detector on the camera's lane channel (see module docstring for the rules).

    Parameters
    ----------
    lane_width_m : float
        Lane width (m).
    min_shift_frac : float
        Minimum lateral shift of a lane change, as a fraction of the lane width.
    max_change_s : float
        Longest lane change (s): the window of the displacement peaks, and the longest fitted
        duration accepted (longer fits are rejected).
    level_s : float
        Median filter length for the lateral position (s).
    max_pass_s : float
        Longest passing phase (s) between the change out and the return.
    target_window_s : float
        A radar target must be in the ego lane within this long before t0 (s).
    target_range_m : float
        ... and closer than this (m).
    min_gain_frac : float
        ... and the ego must gain this fraction of its gap on it before returning (0: no check).
    max_dropout_s : float
        Bridging limit (s): a run of missing lane samples (``lane_id`` or ``lane_offset`` NaN) up to
        this long is bridged by linear interpolation of the lateral position (events overlapping it
        get confidence x 0.7); a longer drop-out is not bridged: the position is held, a lane
        change touching it is rejected, and the drop-out is listed in ``report_``.
    min_change_s : float
        Shortest fitted lane-change duration accepted (s); shorter fits are rejected (a step of
        the lane index without the lateral motion of a lane change).
    pass_margin_m : float
        Without a return (the ego stays in the passing lane): the event ends when the ground gained on
        the lead reaches its gap plus this (m); see the module docstring, rule 3b.
    """

    def __init__(self, lane_width_m: float = 3.5, min_shift_frac: float = 0.6, max_change_s: float = 14.0,
                 level_s: float = 1.0, max_pass_s: float = 90.0, target_window_s: float = 3.0,
                 target_range_m: float = 200.0, min_gain_frac: float = 0.5, max_dropout_s: float = 2.0,
                 min_change_s: float = 1.0, pass_margin_m: float = 20.0) -> None:
        super().__init__(lane_width_m, min_shift_frac, max_change_s, level_s, max_pass_s, target_window_s,
                         target_range_m, min_gain_frac, min_change_s, pass_margin_m)
        self.max_dropout_s = max_dropout_s

    def required_channels(self) -> tuple[str, ...]:
        return ("speed", "lane_id", "lane_offset", "target_valid", "target_distance")

    def _hint(self, missing: list[str]) -> str:
        lane = [c for c in ("lane_id", "lane_offset") if c in missing]
        if lane == ["lane_id"]:
            return ("the log has lane_offset but no lane_id: the lateral position is lane_id * lane_width_m + "
                    "lane_offset, so map the lane index as lane_id (a channel map can derive it from the "
                    "lane-relative offset: derive: lane_index), or use KinematicDetector (yaw rate + radar)")
        if lane == ["lane_offset"]:
            return ("the log has lane_id but no lane_offset: the lane index alone shows no lateral motion to "
                    "fit the start of a lane change; map the offset within the lane as lane_offset, or use "
                    "KinematicDetector (yaw rate + radar)")
        if lane:
            return "without a lane channel use KinematicDetector (yaw rate + radar)"
        return "map them in the channel map"

    def _diagnose(self, t: np.ndarray, data: dict[str, np.ndarray], trip: str, source: str) -> None:
        lid = np.asarray(data["lane_id"], float)
        fin = lid[np.isfinite(lid)]
        if fin.size == 0 or not np.isfinite(data["lane_offset"]).any():
            empty = "lane_id" if fin.size == 0 else "lane_offset"
            raise DetectorError(f"{source}: {empty} has no finite sample (trip {trip!r}); "
                                "check the channel map, or use KinematicDetector (yaw rate + radar)")
        if np.all(fin == fin[0]):
            _log.warning("lane_id never changes in %s (trip %r, constant %g over %.0f s): is the channel mapped "
                         "right? Without a change of lane_id no lane change (and no overtake) can be found",
                         source, trip, fin[0], float(t[-1] - t[0]) if len(t) else 0.0)

    def lateral_position(self, t: np.ndarray, data: dict[str, np.ndarray]) -> tuple[np.ndarray, list[tuple[float, float]]]:
        y = data["lane_id"] * self.lane_width_m + data["lane_offset"]
        bad = ~np.isfinite(y)
        bridged, self.report_ = [], []
        if bad.all():
            raise DetectorError("LaneDetector: lane_id * lane_width_m + lane_offset has no finite sample "
                                "(lane_id and lane_offset are never valid at the same time)")
        if bad.any():
            edges = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(int), [0]])))
            for a, b in zip(edges[::2], edges[1::2]):
                ta, tb = float(t[max(a - 1, 0)]), float(t[min(b, len(t) - 1)])
                (bridged if tb - ta <= self.max_dropout_s else self.report_).append((ta, tb))
            good = ~bad
            y = np.interp(t, t[good], y[good])
            for ta, tb in self.report_:        # long drop-outs: hold the last level, detect nothing inside
                m = (t > ta) & (t < tb)
                y[m] = y[np.searchsorted(t, ta)]
        # crossing a lane marking, lane_id (nearest neighbour) and lane_offset (interpolated) switch at
        # slightly different samples: a one-sample spike of a lane width, removed by a 5-sample median
        return median_filter(y, size=5, mode="nearest"), bridged


class KinematicDetector(_BaseDetector):
    """Detector without a lane channel: lateral displacement from yaw rate and speed (see module docstring).

    Parameters
    ----------
    highpass_s : float
        Window of the high-pass applied to the heading (s).
    heading_filter : {"median", "mean"}
        The high-pass subtracts the running median (robust to the one-signed heading pulse of a
        lane change; default) or the moving average (earlier versions, ``highpass_s = 120``).
    curvature_window_s : float
        Running-median window that removes the road's yaw rate (s; 0: off).
    use_map_curvature : bool
        Subtract ``speed * road_curvature`` where the log has the map channel.
    min_change_s : float
        Shortest fitted lane-change duration accepted (s).
    max_change_s : float
        Longest lane change (s): the window of the displacement peaks, and the longest fitted
        duration accepted (a slow heading drift fits as a 15-25 s "lane change" and is rejected).
    (others as :class:`LaneDetector`)
    """

    def __init__(self, lane_width_m: float = 3.5, min_shift_frac: float = 0.6, max_change_s: float = 14.0,
                 level_s: float = 1.0, max_pass_s: float = 90.0, target_window_s: float = 3.0,
                 target_range_m: float = 200.0, min_gain_frac: float = 0.5, highpass_s: float = 40.0,
                 curvature_window_s: float = 30.0, use_map_curvature: bool = True,
                 heading_filter: str = "median", min_change_s: float = 2.0, pass_margin_m: float = 20.0) -> None:
        super().__init__(lane_width_m, min_shift_frac, max_change_s, level_s, max_pass_s, target_window_s,
                         target_range_m, min_gain_frac, min_change_s, pass_margin_m)
        self.highpass_s = highpass_s
        self.curvature_window_s = curvature_window_s
        self.use_map_curvature = use_map_curvature
        self.heading_filter = heading_filter

    def _check(self, data: dict[str, np.ndarray], source: str) -> None:
        if self.heading_filter not in ("median", "mean"):     # checked when used: __init__ only stores
            raise DetectorError(f"KinematicDetector: heading_filter = {self.heading_filter!r} is invalid: "
                                f"expected 'median' or 'mean' (detector.heading_filter)")
        super()._check(data, source)

    def required_channels(self) -> tuple[str, ...]:
        return ("speed", "yaw_rate", "target_valid", "target_distance")

    def _hint(self, missing: list[str]) -> str:
        return "map them in the channel map (yaw_rate: the IMU or ESC yaw rate)"

    @staticmethod
    def _running_median(x: np.ndarray, dt: float, window_s: float) -> np.ndarray:
        """Running median over ``window_s``, computed on a 5 Hz decimation (fast, same shape)."""
        step = max(1, int(round(0.2 / dt)))
        n = len(x) // step * step
        if n < 3 * step:
            return np.full_like(x, np.median(x) if len(x) else 0.0)
        coarse = x[:n].reshape(-1, step).mean(axis=1)
        w = max(3, int(round(window_s / (step * dt))) | 1)
        med = median_filter(coarse, size=w, mode="nearest")
        return np.interp(np.arange(len(x)), np.arange(len(med)) * step + (step - 1) / 2, med)

    def _aligned_map(self, dt: float, v: np.ndarray, yr: np.ndarray, kappa: np.ndarray) -> np.ndarray:
        """The map's curvature shifted along the road by the offset (+-40 m) that best explains the yaw rate."""
        dist = np.cumsum(v) * dt
        ok = np.isfinite(kappa)
        k0 = np.where(ok, kappa, 0.0)
        best, best_err = k0, np.inf
        for shift in np.arange(-40.0, 40.1, 2.0):
            k = np.interp(dist + shift, dist, k0)
            err = float(np.sum(((yr - v * k) ** 2)[ok]))
            if err < best_err:
                best, best_err = k, err
        return np.where(ok, best, np.nan)

    def road_yaw_rate(self, t: np.ndarray, data: dict[str, np.ndarray]) -> np.ndarray:
        """The road's own yaw rate (rad/s): ``speed * road_curvature`` where the map has it (aligned along
        the road), elsewhere a running median of the yaw rate; then the running median of what remains."""
        dt = float(np.median(np.diff(t)))
        v = np.nan_to_num(data["speed"])
        yr = np.nan_to_num(data["yaw_rate"] - np.nanmedian(data["yaw_rate"]))
        cw = self.curvature_window_s
        med = self._running_median(yr, dt, cw) if cw > 0 else np.zeros_like(yr)
        if self.use_map_curvature and "road_curvature" in data and np.isfinite(data["road_curvature"]).any():
            kappa = self._aligned_map(dt, v, yr, np.asarray(data["road_curvature"], float))
            road = np.where(np.isfinite(kappa), v * np.nan_to_num(kappa), med)
            if self.curvature_window_s > 0:
                road = road + self._running_median(yr - road, dt, cw)
            return road
        return med

    def lateral_position(self, t: np.ndarray, data: dict[str, np.ndarray]) -> tuple[np.ndarray, list[tuple[float, float]]]:
        dt = float(np.median(np.diff(t)))
        n = max(3, int(self.highpass_s / dt))
        yr = np.nan_to_num(data["yaw_rate"] - np.nanmedian(data["yaw_rate"])) - self.road_yaw_rate(t, data)
        psi = np.cumsum(yr) * dt
        if self.heading_filter == "median":      # robust to the one-signed heading pulses of lane changes
            psi = psi - self._running_median(psi, dt, self.highpass_s)
        else:
            psi = psi - uniform_filter1d(psi, n, mode="nearest")
        vy = np.nan_to_num(data["speed"]) * psi
        y = np.cumsum(vy) * dt             # drifts slowly; only differences over max_change_s are used
        self.report_ = []
        return y, []
