"""The lead target from radar tracks: the nearest valid track near the ego axis, per radar cycle.

:func:`lead_from_tracks` is the rule behind the channel-map source ``radar:toyota_tracks``
(:mod:`copacc.data.ingest.readers_can`): from the 16 Toyota radar tracks it makes
``target_distance``, ``target_rel_speed`` and ``target_valid``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["LeadTrack", "lead_from_tracks", "RADAR_TRACKS_SOURCE", "LEAD_CHANNELS", "TOYOTA_TRACK_MESSAGES"]

#: Channel-map source marker: build the lead target from the Toyota radar tracks.
RADAR_TRACKS_SOURCE = "radar:toyota_tracks"
#: Canonical channels the lead-target rule can fill -> the output of :func:`lead_from_tracks` they take.
LEAD_CHANNELS: dict[str, str] = {"target_distance": "distance", "target_rel_speed": "rel_speed",
                                 "target_valid": "valid"}
#: The 16 radar track messages of the Toyota (TSS-P) radar, ``toyota_adas.dbc``.
TOYOTA_TRACK_MESSAGES: tuple[str, ...] = tuple(f"TRACK_A_{i}" for i in range(16))
_TRACK_SIGNALS = ("LONG_DIST", "LAT_DIST", "REL_SPEED", "VALID")
_LEAD_DEFAULTS: dict[str, float] = {"max_lateral_m": 1.5, "max_range_m": 255.0, "cycle_gap_s": 0.02}


class LeadTrack(NamedTuple):
    """Lead target per radar cycle (output of :func:`lead_from_tracks`)."""

    t: np.ndarray          #: cycle time (s): time of the cycle's last track frame
    distance: np.ndarray   #: LONG_DIST of the chosen track (m), NaN without target
    rel_speed: np.ndarray  #: REL_SPEED of the chosen track (m/s, target minus ego), NaN without target
    valid: np.ndarray      #: 1.0 if a track was chosen, else 0.0
    track: np.ndarray      #: index of the chosen track, -1 without target


def lead_from_tracks(t: np.ndarray, track: np.ndarray, long_dist: np.ndarray, lat_dist: np.ndarray,
                     rel_speed: np.ndarray, valid: np.ndarray, *, max_lateral_m: float = 1.5,
                     max_range_m: float = 255.0, cycle_gap_s: float = 0.02) -> LeadTrack:
    """Pick the lead target in each radar cycle: the **nearest valid track near the ego axis**.

    The rule, per radar cycle:

    1. A *cycle* is one burst of track frames. Frames (in time order) belong to the current cycle
       until a track index repeats or more than ``cycle_gap_s`` passes since the previous frame
       (the RAV4 radar sends its 16 tracks within ~3 ms, every 50 ms). The cycle's time is that
       of its last frame — when all its information is available.
    2. Candidates are the tracks of the cycle with ``VALID == 1``, ``|LAT_DIST| < max_lateral_m``
       and ``LONG_DIST < max_range_m`` (the radar reports 255 m and more for "no measurement").
    3. The lead is the candidate with the smallest ``LONG_DIST``; its ``LONG_DIST`` and
       ``REL_SPEED`` (target minus ego: negative when closing) are the cycle's target distance and
       relative speed, and ``valid`` is 1. Without a candidate: NaN, NaN, 0.

    This is a geometric rule (a straight lane of ``2 * max_lateral_m``); it does not follow lane
    curvature and does not track over time, so in curves or with a car cutting in it may switch
    targets from one cycle to the next.

    Parameters
    ----------
    t : ndarray (N,)
        Frame times (s), non-decreasing.
    track : ndarray (N,)
        Track index of each frame (0 .. 15).
    long_dist, lat_dist, rel_speed, valid : ndarray (N,)
        Decoded ``LONG_DIST`` (m), ``LAT_DIST`` (m), ``REL_SPEED`` (m/s), ``VALID`` (0/1).
    max_lateral_m : float
        Half-width of the ego corridor (m).
    max_range_m : float
        Distances at or beyond this are not measurements.
    cycle_gap_s : float
        A longer pause between two track frames starts a new cycle.

    Returns
    -------
    LeadTrack
        One entry per cycle.

    Examples
    --------
    Two cycles of three tracks: in the first, track 1 is nearer than track 0 but 2 m to the side,
    so track 0 leads; in the second no track is valid and in the corridor.

    >>> import numpy as np
    >>> t = np.array([0.0, 0.001, 0.002, 0.05, 0.051, 0.052])
    >>> lead = lead_from_tracks(t, np.array([0, 1, 2, 0, 1, 2]),
    ...                         long_dist=np.array([40.0, 20.0, 60.0, 40.0, 20.0, 60.0]),
    ...                         lat_dist=np.array([0.3, 2.0, -0.5, 0.3, 2.0, -0.5]),
    ...                         rel_speed=np.array([-1.0, 0.0, 2.0, -1.0, 0.0, 2.0]),
    ...                         valid=np.array([1, 1, 1, 0, 1, 0]))
    >>> lead.t.tolist(), lead.distance.tolist(), lead.rel_speed.tolist(), lead.valid.tolist()
    ([0.002, 0.052], [40.0, nan], [-1.0, nan], [1.0, 0.0])
    """
    t = np.asarray(t, float)
    arrs = [np.asarray(a, float) for a in (track, long_dist, lat_dist, rel_speed, valid)]
    if any(a.shape != t.shape for a in arrs) or t.ndim != 1:
        raise ValueError(f"lead_from_tracks: all inputs must be 1-D of the same length, got "
                         f"{[t.shape] + [a.shape for a in arrs]}")
    trk, dist, lat, vrel, ok = arrs
    if len(t) and np.any(np.diff(t) < 0):
        raise ValueError("lead_from_tracks: frame times must be non-decreasing")
    # cycle id per frame
    cyc = np.zeros(len(t), dtype=np.int64)
    seen: set[float] = set()
    k = 0
    for i in range(len(t)):
        if i and (trk[i] in seen or t[i] - t[i - 1] > cycle_gap_s):
            k += 1
            seen = set()
        seen.add(trk[i])
        cyc[i] = k
    n = k + 1 if len(t) else 0
    t_c = np.full(n, np.nan)
    if n:
        last = np.append(np.flatnonzero(np.diff(cyc)), len(t) - 1)
        t_c = t[last]
    cand = (ok == 1) & (np.abs(lat) < max_lateral_m) & (dist < max_range_m) & np.isfinite(dist)
    out_d = np.full(n, np.nan)
    out_v = np.full(n, np.nan)
    out_k = np.full(n, -1, dtype=np.int64)
    idx = np.flatnonzero(cand)
    if len(idx):
        # nearest candidate per cycle: sort candidates by (cycle, distance), take the first of each cycle
        order = idx[np.lexsort((dist[idx], cyc[idx]))]
        first = order[np.append(True, np.diff(cyc[order]) != 0)]
        out_d[cyc[first]] = dist[first]
        out_v[cyc[first]] = vrel[first]
        out_k[cyc[first]] = trk[first].astype(np.int64)
    return LeadTrack(t_c, out_d, out_v, (out_k >= 0).astype(float), out_k)
