"""Readers for raw CAN logs: candump files and frame arrays, decoded with DBC files (cantools).

Every frame is looked up by its identifier in the DBC files; the messages a channel map names are
decoded (cantools, ``decode_choices=False``), the named signals are kept and converted to the
canonical units with :meth:`ChannelMap.convert`. Timestamps become relative to the first frame of
the log (any bus, decoded or not); the absolute time of that frame is kept in ``meta["t_origin"]``.

Short payloads are padded
    A payload shorter than the DBC message length is **padded with 0x00 bytes** before decoding
    (numpy's ``|S8`` arrays drop trailing zero bytes, and some loggers truncate frames); the number
    of padded frames per message is reported in ``meta["padded_frames"]``. Longer payloads are
    decoded from their first bytes (cantools ``allow_excess``).

Source syntax of a CAN channel-map entry
    ``[BUS:]MESSAGE.SIGNAL[+MESSAGE.SIGNAL...]``

    * ``MESSAGE.SIGNAL`` — one signal of one DBC message, e.g. ``SPEED.SPEED``.
    * ``BUS:`` — optional bus restriction, e.g. ``can0:SPEED.SPEED``: only frames seen on that bus
      are decoded. The same restriction may be given as a ``bus: can0`` key of the entry (both
      together must agree). Bus names are the candump interface names (``can0``, ``can1`` ...); in
      :func:`read_can_arrays` they are ``can{src}``. A source *without* a bus whose frame id occurs
      on more than one bus is an error (the same id often means different messages on different
      buses, e.g. 0x224 is BRAKE_MODULE on the RAV4 car bus and TRACK_B_4 on its radar bus).
    * ``+`` — sum of several signals **of the same message** (decoded from the same frame), e.g.
      ``STEER_ANGLE_SENSOR.STEER_ANGLE+STEER_ANGLE_SENSOR.STEER_FRACTION`` (Toyota sends the
      steering angle as a coarse 1.5 deg part plus a 0.1 deg fraction).
    * ``radar:toyota_tracks`` (:data:`RADAR_TRACKS_SOURCE`, optionally ``can1:radar:toyota_tracks``)
      — not a signal but the lead-target rule :func:`lead_from_tracks` applied to the 16 Toyota radar
      tracks ``TRACK_A_0 .. TRACK_A_15``; allowed for ``target_distance``, ``target_rel_speed`` and
      ``target_valid``. Optional entry keys ``max_lateral_m`` (default 1.5), ``max_range_m``
      (default 255) and ``cycle_gap_s`` (default 0.02) set the rule's parameters.

    An entry with ``optional: true`` whose message has no frames in the log is left out and listed
    in ``meta["missing"]``; without it, that is an error naming the file and the message.

Examples
--------
>>> parse_can_source("can0:SPEED.SPEED")
CanSource(bus='can0', message='SPEED', signals=('SPEED',), radar=False)
>>> parse_can_source("STEER_ANGLE_SENSOR.STEER_ANGLE+STEER_ANGLE_SENSOR.STEER_FRACTION").signals
('STEER_ANGLE', 'STEER_FRACTION')
>>> parse_can_source("can1:radar:toyota_tracks")
CanSource(bus='can1', message=None, signals=(), radar=True)
"""

from __future__ import annotations

import difflib
import logging
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from copacc.data.ingest.channel_map import ChannelMap, ChannelMapError
from copacc.data.ingest.raw import RawLog

__all__ = ["CanReadError", "CanSource", "LeadTrack", "RADAR_TRACKS_SOURCE", "LEAD_CHANNELS",
           "TOYOTA_TRACK_MESSAGES", "parse_can_source", "load_dbcs", "lead_from_tracks",
           "read_candump", "read_can_arrays"]

_log = logging.getLogger(__name__)

#: Channel-map source marker: build the lead target from the Toyota radar tracks.
RADAR_TRACKS_SOURCE = "radar:toyota_tracks"
#: Canonical channels the lead-target rule can fill -> the output of :func:`lead_from_tracks` they take.
LEAD_CHANNELS: dict[str, str] = {"target_distance": "distance", "target_rel_speed": "rel_speed",
                                 "target_valid": "valid"}
#: The 16 radar track messages of the Toyota (TSS-P) radar, ``toyota_adas.dbc``.
TOYOTA_TRACK_MESSAGES: tuple[str, ...] = tuple(f"TRACK_A_{i}" for i in range(16))
_TRACK_SIGNALS = ("LONG_DIST", "LAT_DIST", "REL_SPEED", "VALID")
_LEAD_DEFAULTS: dict[str, float] = {"max_lateral_m": 1.5, "max_range_m": 255.0, "cycle_gap_s": 0.02}

PathLike = str | os.PathLike[str]


class CanReadError(ChannelMapError):
    """A CAN log that cannot be read as asked; the message names the file and what was expected."""


@dataclass(frozen=True)
class CanSource:
    """A parsed channel-map source (see the module docstring for the syntax)."""

    bus: str | None
    message: str | None
    signals: tuple[str, ...]
    radar: bool = False


_TERM = re.compile(r"^([A-Za-z_][\w]*)\.([A-Za-z_][\w]*)$")


def parse_can_source(source: str, bus: str | None = None) -> CanSource:
    """Parse ``[BUS:]MESSAGE.SIGNAL[+MESSAGE.SIGNAL...]`` or ``[BUS:]radar:toyota_tracks``.

    Parameters
    ----------
    source : str
        The ``source`` of a channel-map entry.
    bus : str, optional
        The entry's ``bus`` key; must agree with a bus prefix if both are given.

    Raises
    ------
    ValueError
        If the source does not follow the syntax, or the two bus restrictions disagree.
    """
    s = source.strip()
    radar = s == RADAR_TRACKS_SOURCE or s.endswith(":" + RADAR_TRACKS_SOURCE)
    body = s[: -len(RADAR_TRACKS_SOURCE)].rstrip(":") if radar else s
    prefix: str | None = None
    if radar:
        prefix = body or None
    elif ":" in body:
        prefix, body = body.split(":", 1)
    if prefix is not None and (not prefix or ":" in prefix or "." in prefix):
        raise ValueError(f"source {source!r}: bad bus prefix {prefix!r} (expected e.g. 'can0:MESSAGE.SIGNAL')")
    if bus is not None and prefix is not None and str(bus) != prefix:
        raise ValueError(f"source {source!r}: bus prefix {prefix!r} disagrees with the entry's bus {bus!r}")
    the_bus = prefix if prefix is not None else (str(bus) if bus is not None else None)
    if radar:
        return CanSource(the_bus, None, (), True)
    terms = [_TERM.match(p.strip()) for p in body.split("+")]
    if not all(terms):
        raise ValueError(f"source {source!r}: expected '[BUS:]MESSAGE.SIGNAL[+MESSAGE.SIGNAL...]' "
                         f"or '{RADAR_TRACKS_SOURCE}'")
    msgs = {m.group(1) for m in terms if m}
    if len(msgs) != 1:
        raise ValueError(f"source {source!r}: a '+' sum must take all its signals from one message, got {sorted(msgs)}")
    return CanSource(the_bus, msgs.pop(), tuple(m.group(2) for m in terms if m), False)


# ------------------------------------------------------------------------------------------ DBCs

@lru_cache(maxsize=16)
def _load_dbc_cached(path: str, mtime: float) -> Any:
    import cantools

    return cantools.database.load_file(path, strict=False)


def load_dbcs(dbc_paths: PathLike | Sequence[PathLike]) -> list[tuple[Path, Any]]:
    """Load DBC files with cantools (``strict=False``); return ``[(path, database), ...]`` in order.

    Raises
    ------
    FileNotFoundError
        Naming a DBC file that does not exist.
    CanReadError
        Naming a DBC file cantools cannot parse, or if no DBC is given.
    """
    paths = [dbc_paths] if isinstance(dbc_paths, (str, os.PathLike)) else list(dbc_paths)
    if not paths:
        raise CanReadError("no DBC file given (expected one or more .dbc paths)")
    out = []
    for p in map(Path, paths):
        if not p.is_file():
            raise FileNotFoundError(f"DBC file {p} not found (expected a CAN database in DBC format)")
        try:
            out.append((p, _load_dbc_cached(str(p.resolve()), p.stat().st_mtime)))
        except Exception as err:  # cantools raises several parser error types
            raise CanReadError(f"DBC file {p}: cannot be parsed by cantools: {err}") from err
    return out


def _find_message(dbcs: list[tuple[Path, Any]], name: str) -> tuple[Any, Path] | None:
    hits = []
    for p, db in dbcs:
        try:
            hits.append((db.get_message_by_name(name), p))
        except KeyError:
            continue
    if len(hits) > 1:
        _log.warning("message %s is defined in %s; using %s", name, [str(p) for _, p in hits], hits[0][1])
    return hits[0] if hits else None


# ------------------------------------------------------------------------------- lead-target rule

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


# ------------------------------------------------------------------------------------- decoding

@dataclass
class _Plan:
    canonical: str
    source: CanSource
    optional: bool
    message: Any = None


def _bus_names(bus: np.ndarray) -> str:
    return ", ".join(sorted(set(bus.tolist())))


def _close(name: str, dbcs: list[tuple[Path, Any]]) -> list[str]:
    names = [m.name for _, db in dbcs for m in db.messages]
    return difflib.get_close_matches(name, names, n=3)


def _plan(channel_map: ChannelMap, dbcs: list[tuple[Path, Any]], where: str) -> list[_Plan]:
    files = [str(p) for p, _ in dbcs]
    plans = []
    lead_params: dict[str, float] = {}
    for canon, entry in channel_map.entries_.items():
        raw = channel_map.channels[canon]
        head = f"{where}: channel map {channel_map.name!r}, channel {canon!r}"
        try:
            src = parse_can_source(entry.source, raw.get("bus"))
        except ValueError as err:
            raise CanReadError(f"{head}: {err}") from None
        plan = _Plan(canon, src, bool(raw.get("optional", False)))
        if src.radar:
            if canon not in LEAD_CHANNELS:
                raise CanReadError(f"{head}: source {RADAR_TRACKS_SOURCE!r} only fills {sorted(LEAD_CHANNELS)}")
            for key in _LEAD_DEFAULTS:
                if key in raw:
                    if key in lead_params and lead_params[key] != float(raw[key]):
                        raise CanReadError(f"{head}: {key}={raw[key]} disagrees with {lead_params[key]} "
                                           f"of another lead channel")
                    lead_params[key] = float(raw[key])
            missing = [m for m in TOYOTA_TRACK_MESSAGES if _find_message(dbcs, m) is None]
            if missing:
                raise CanReadError(f"{head}: source {RADAR_TRACKS_SOURCE!r} needs the radar track messages "
                                   f"{missing[0]}..{missing[-1]} (signals {list(_TRACK_SIGNALS)}), not found "
                                   f"in the DBC files {files} (expected e.g. toyota_adas.dbc)")
        else:
            found = _find_message(dbcs, src.message or "")
            if found is None:
                hint = _close(src.message or "", dbcs)
                raise CanReadError(f"{head}: message {src.message!r} (source {entry.source!r}) is not in the DBC "
                                   f"files {files}" + (f"; close matches: {hint}" if hint else ""))
            msg, _ = found
            names = [s.name for s in msg.signals]
            for sig in src.signals:
                if sig not in names:
                    raise CanReadError(f"{head}: message {src.message!r} has no signal {sig!r} "
                                       f"(it has {names})")
            plan.message = msg
        plans.append(plan)
    for p in plans:
        if p.source.radar:
            p.message = {**_LEAD_DEFAULTS, **lead_params}
    return plans


def _pad(payload: bytes, length: int) -> bytes:
    return payload if len(payload) >= length else payload + b"\x00" * (length - len(payload))


def _decode_frames(source: str, t_abs: np.ndarray, bus: np.ndarray, ids: np.ndarray,
                   payloads: Sequence[bytes], dbcs: list[tuple[Path, Any]], plans: list[_Plan],
                   channel_map: ChannelMap, buses: Sequence[str] | None, fmt: str) -> RawLog:
    """Shared core of :func:`read_candump` and :func:`read_can_arrays` (see the module docstring)."""
    n = len(t_abs)
    if n == 0:
        raise CanReadError(f"{source}: no CAN frames in the log (expected {fmt} frames)")
    t_origin = float(np.min(t_abs))
    t_rel = t_abs - t_origin
    allowed = np.ones(n, bool) if buses is None else np.isin(bus, list(buses))
    known_ids = {m.frame_id for _, db in dbcs for m in db.messages}
    decodable = allowed & np.isin(ids, list(known_ids))
    if not decodable.any():
        raise CanReadError(f"{source}: none of its {n} frames (buses {_bus_names(bus)}"
                           + (f", restricted to {list(buses)}" if buses is not None else "")
                           + f") has an identifier defined in the DBC files {[str(p) for p, _ in dbcs]} "
                           f"(expected frames of those messages)")
    meta: dict[str, Any] = {"format": fmt, "t_origin": t_origin, "dbc": [str(p) for p, _ in dbcs],
                            "n_frames": int(n), "n_decodable_frames": int(decodable.sum()),
                            "buses": {str(b): int(c) for b, c in zip(*np.unique(bus, return_counts=True))},
                            "padded_frames": {}, "decode_errors": {}, "missing": []}
    signals: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    cache: dict[tuple[str, str | None], tuple[np.ndarray, dict[str, np.ndarray]]] = {}

    def frames_of(msg: Any, want_bus: str | None, canon: str, src_text: str) -> np.ndarray:
        sel = allowed & (ids == msg.frame_id)
        if want_bus is not None:
            sel &= bus == want_bus
        elif sel.any():
            on = sorted(set(bus[sel].tolist()))
            if len(on) > 1:
                raise CanReadError(f"{source}: channel {canon!r}: frames with id 0x{msg.frame_id:X} ({msg.name}) "
                                   f"occur on buses {on}; the same id may be another message on another bus — "
                                   f"restrict the source to one bus, e.g. '{on[0]}:{src_text}'")
        return np.flatnonzero(sel)

    def decode(msg: Any, want_bus: str | None, idx: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        key = (msg.name, want_bus)
        if key in cache:
            return cache[key]
        length = msg.length
        cols: dict[str, list[float]] = {s.name: [] for s in msg.signals}
        keep = []
        n_pad = n_err = 0
        for i in idx:
            p = bytes(payloads[i])
            if len(p) < length:
                n_pad += 1
                p = _pad(p, length)
            try:
                d = msg.decode(p, decode_choices=False, scaling=True)
            except Exception as err:  # noqa: BLE001 - a corrupt frame must not stop the read; it is counted
                n_err += 1
                if n_err == 1:
                    _log.warning("%s: frame %d (%s, t=%.6f s) cannot be decoded: %s", source, i, msg.name,
                                 t_rel[i], err)
                continue
            keep.append(i)
            for s in cols:
                v = d.get(s, np.nan)
                cols[s].append(float(v) if isinstance(v, (int, float)) else np.nan)
        if n_pad:
            meta["padded_frames"][msg.name] = meta["padded_frames"].get(msg.name, 0) + n_pad
        if n_err:
            meta["decode_errors"][msg.name] = n_err
        out = (t_rel[np.asarray(keep, dtype=np.int64)], {s: np.asarray(v, float) for s, v in cols.items()})
        cache[key] = out
        return out

    lead: LeadTrack | None = None
    for plan in plans:
        canon, src = plan.canonical, plan.source
        src_text = channel_map.entries_[canon].source.split(":", 1)[-1]
        if src.radar:
            if lead is None:
                lead = _lead(source, plans, dbcs, frames_of, decode, src, meta)
            if lead is None or len(lead.t) == 0:
                if plan.optional:
                    meta["missing"].append(canon)
                    continue
                raise CanReadError(f"{source}: channel {canon!r}: no radar track frames {TOYOTA_TRACK_MESSAGES[0]}.."
                                   f"{TOYOTA_TRACK_MESSAGES[-1]}" + (f" on bus {src.bus}" if src.bus else "")
                                   + f" in the log (buses {_bus_names(bus)})")
            vals = getattr(lead, LEAD_CHANNELS[canon])
            signals[canon] = (lead.t.copy(), channel_map.convert(canon, vals))
            continue
        msg = plan.message
        idx = frames_of(msg, src.bus, canon, src_text)
        if len(idx) == 0:
            if plan.optional:
                meta["missing"].append(canon)
                _log.info("%s: optional channel %r: no frames of %s", source, canon, msg.name)
                continue
            raise CanReadError(f"{source}: channel {canon!r}: no frames of message {msg.name} "
                               f"(id 0x{msg.frame_id:X})" + (f" on bus {src.bus}" if src.bus else "")
                               + f" in the log (buses {_bus_names(bus)}); mark the entry 'optional: true' "
                               f"if it may be absent")
        tt, cols = decode(msg, src.bus, idx)
        raw = np.sum([cols[s] for s in src.signals], axis=0) if len(tt) else np.zeros(0)
        signals[canon] = (tt, channel_map.convert(canon, raw))
    if not signals:
        raise CanReadError(f"{source}: no channel of map {channel_map.name!r} could be read "
                           f"(missing: {meta['missing']})")
    if meta["padded_frames"]:
        _log.info("%s: padded short payloads with 0x00: %s", source, meta["padded_frames"])
    return RawLog(source=source, signals=signals, meta=meta)


def _lead(source: str, plans: list[_Plan], dbcs: list[tuple[Path, Any]], frames_of: Any, decode: Any,
          src: CanSource, meta: dict[str, Any]) -> LeadTrack | None:
    params = next(p.message for p in plans if p.source.radar)
    buses = {p.source.bus for p in plans if p.source.radar}
    if len(buses) > 1:
        raise CanReadError(f"{source}: the lead channels name different buses {sorted(map(str, buses))}")
    parts: list[tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]] = []
    for k, name in enumerate(TOYOTA_TRACK_MESSAGES):
        found = _find_message(dbcs, name)
        assert found is not None  # checked by _plan
        msg = found[0]
        idx = frames_of(msg, src.bus, "target_distance", f"{RADAR_TRACKS_SOURCE}")
        if len(idx) == 0:
            continue
        tt, cols = decode(msg, src.bus, idx)
        parts.append((tt, np.full(len(tt), float(k)), cols))
    if not parts:
        return None
    t = np.concatenate([p[0] for p in parts])
    trk = np.concatenate([p[1] for p in parts])
    cols = {s: np.concatenate([p[2][s] for p in parts]) for s in _TRACK_SIGNALS}
    order = np.lexsort((trk, t))
    lead = lead_from_tracks(t[order], trk[order], cols["LONG_DIST"][order], cols["LAT_DIST"][order],
                            cols["REL_SPEED"][order], cols["VALID"][order], **params)
    meta["lead_rule"] = {"rule": "nearest valid track with |LAT_DIST| < max_lateral_m", **params,
                         "n_cycles": int(len(lead.t)), "valid_fraction": float(lead.valid.mean()) if len(lead.t) else 0.0}
    return lead


# --------------------------------------------------------------------------------------- readers

def read_candump(path: PathLike, dbc_paths: PathLike | Sequence[PathLike], channel_map: ChannelMap,
                 buses: Sequence[str] | None = None) -> RawLog:
    """Read a can-utils ``candump -L`` log (python-can) and decode it into canonical channels.

    Parameters
    ----------
    path : str or Path
        The candump log, lines like ``(1533198888.584930) can0 0B4#000000001D0B7A5E``.
    dbc_paths : path or sequence of paths
        DBC files (cantools, ``strict=False``). A message name is looked up in them in order.
    channel_map : ChannelMap
        Canonical channel -> source (``[BUS:]MESSAGE.SIGNAL``, see the module docstring), unit, ...
    buses : sequence of str, optional
        Read only frames of these interfaces (e.g. ``["can0", "can1"]``); default all.

    Returns
    -------
    RawLog
        Times in s relative to the log's first frame; ``meta["t_origin"]`` is that frame's absolute
        timestamp. Payloads shorter than the DBC message length are padded with 0x00 before decoding
        (counted in ``meta["padded_frames"]``). Interface names are taken as written (``can0``); a
        purely numeric interface ``n`` becomes ``can{n}``.

    Raises
    ------
    FileNotFoundError
        Naming the missing log or DBC file.
    CanReadError
        Naming the file, if a line cannot be parsed, a map source's message is not in the DBCs, no
        frame of the log has an id in the DBCs, or a required message has no frames.
    """
    import can

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"candump log {p} not found (expected a can-utils 'candump -L' text file)")
    dbcs = load_dbcs(dbc_paths)
    plans = _plan(channel_map, dbcs, str(p))      # a bad map fails before the log is read
    t: list[float] = []
    bus: list[str] = []
    ids: list[int] = []
    payloads: list[bytes] = []
    n_skipped = 0
    try:
        for msg in can.CanutilsLogReader(p):
            if msg.is_error_frame or msg.is_remote_frame:
                n_skipped += 1
                continue
            ch = msg.channel
            t.append(msg.timestamp)
            bus.append(f"can{ch}" if isinstance(ch, int) else str(ch))
            ids.append(msg.arbitration_id)
            payloads.append(bytes(msg.data))
    except (ValueError, IndexError) as err:
        raise CanReadError(f"{p}: line {len(t) + n_skipped + 1} (or near it) is not a candump -L line "
                           f"'(timestamp) interface ID#DATA': {err}") from None
    log = _decode_frames(str(p), np.asarray(t, float), np.asarray(bus, dtype=str), np.asarray(ids, np.int64),
                         payloads, dbcs, plans, channel_map, buses, "candump")
    log.meta["skipped_error_or_remote_frames"] = n_skipped
    return log


def read_can_arrays(t: np.ndarray, src: np.ndarray, address: np.ndarray, data: Sequence[bytes] | np.ndarray,
                    dbc_paths: PathLike | Sequence[PathLike], channel_map: ChannelMap,
                    buses: Sequence[str] | None = None, source: str = "<can arrays>") -> RawLog:
    """Decode CAN frames given as arrays (comma2k19 ``processed_log/CAN/raw_can`` layout).

    Parameters
    ----------
    t : ndarray (N,)
        Frame times, in the channel map's ``time_unit`` (comma2k19: boot time in s).
    src : ndarray (N,) of int
        Bus of each frame; bus names are ``can{src}`` (comma2k19/panda: 0 car bus, 1 radar bus,
        128/129 frames the panda transmitted onto bus 0/1).
    address : ndarray (N,) of int
        Arbitration ids.
    data : ndarray (N,) of bytes (e.g. ``|S8``) or sequence of bytes
        Payloads. numpy's fixed-width bytes drop trailing 0x00 bytes; payloads shorter than the
        DBC message length are therefore padded with 0x00 before decoding.
    dbc_paths, channel_map, buses
        As in :func:`read_candump`.
    source : str
        Name of the log in errors and in :attr:`RawLog.source` (e.g. the segment folder).

    Returns
    -------
    RawLog
        As :func:`read_candump` (times relative to the earliest frame, ``meta["t_origin"]``).

    Examples
    --------
    A one-message DBC and two frames on bus 0; the numpy ``|S8`` array drops the trailing 0x00
    byte of each payload, and both are padded back to the message's 8 bytes.

    >>> import tempfile, numpy as np
    >>> from pathlib import Path
    >>> from copacc.data.ingest.channel_map import ChannelMap, ChannelMapError
    >>> dbc = Path(tempfile.mkdtemp()) / "demo.dbc"
    >>> _ = dbc.write_text('VERSION ""\\nBS_:\\nBU_: XXX\\nBO_ 180 SPEED: 8 XXX\\n'
    ...                    ' SG_ SPEED : 47|16@0+ (0.01,0) [0|250] "km/h" XXX\\n')
    >>> cm = ChannelMap("demo", {"speed": {"source": "can0:SPEED.SPEED", "unit": "km/h"}})
    >>> data = np.array([bytes([0, 0, 0, 0, 0, 0x0E, 0x10, 0]), bytes([0, 0, 0, 0, 0, 0x1C, 0x20])], dtype="S8")
    >>> log = read_can_arrays(np.array([100.0, 100.5]), np.array([0, 0]), np.array([180, 180]), data, dbc, cm)
    >>> log.signals["speed"][0].tolist(), log.signals["speed"][1].round(3).tolist()
    ([0.0, 0.5], [10.0, 20.0])
    >>> log.meta["t_origin"], log.meta["padded_frames"]
    (100.0, {'SPEED': 2})
    """
    dbcs = load_dbcs(dbc_paths)
    plans = _plan(channel_map, dbcs, source)
    t = np.asarray(t, float)
    src = np.asarray(src)
    address = np.asarray(address, np.int64)
    if not (t.shape == src.shape == address.shape and t.ndim == 1 and len(data) == len(t)):
        raise CanReadError(f"{source}: t {t.shape}, src {src.shape}, address {address.shape} and data "
                           f"({len(data)}) must be 1-D arrays of one length")
    bus = np.asarray([f"can{int(s)}" for s in src], dtype=str) if len(src) else np.zeros(0, dtype=str)
    return _decode_frames(source, channel_map.convert_time(t), bus, address, data, dbcs, plans, channel_map,
                          buses, "can arrays")
