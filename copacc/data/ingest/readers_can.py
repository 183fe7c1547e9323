"""Readers for raw CAN logs: candump files and frame arrays, decoded with DBC files (cantools).

Three modules: this one reads (candump parsing, the shared frame decoder, the readers);
:mod:`~copacc.data.ingest.can_dbc` parses channel-map sources and loads and plans the DBC messages;
:mod:`~copacc.data.ingest.can_lead` picks the lead target from radar tracks. Their public names are
importable from here.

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

import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from copacc.data.ingest.can_dbc import (
    CanReadError,
    CanSource,
    _bus_names,
    _find_message,
    _pad,
    _Plan,
    _plan,
    load_dbcs,
    parse_can_source,
)
from copacc.data.ingest.can_lead import (
    _TRACK_SIGNALS,
    LEAD_CHANNELS,
    RADAR_TRACKS_SOURCE,
    TOYOTA_TRACK_MESSAGES,
    LeadTrack,
    lead_from_tracks,
)
from copacc.data.ingest.channel_map import ChannelMap
from copacc.data.ingest.raw import RawLog

__all__ = ["CanReadError", "CanSource", "LeadTrack", "RADAR_TRACKS_SOURCE", "LEAD_CHANNELS",
           "TOYOTA_TRACK_MESSAGES", "parse_can_source", "load_dbcs", "lead_from_tracks",
           "read_candump", "read_can_arrays"]

_log = logging.getLogger(__name__)

PathLike = str | os.PathLike[str]


def _frames_of(source: str, allowed: np.ndarray, ids: np.ndarray, bus: np.ndarray, msg: Any, want_bus: str | None,
               canon: str, src_text: str) -> np.ndarray:
    """Positions of the allowed frames of message ``msg`` (on ``want_bus``; without a bus, the id must
    occur on one bus only: the same id may be another message elsewhere)."""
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


def _decode_message(source: str, msg: Any, idx: np.ndarray, payloads: Sequence[bytes], t_rel: np.ndarray,
                    meta: dict[str, Any]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Decode the frames ``idx`` of message ``msg``: the times of the decoded ones and each signal's
    values (NaN for a non-numeric value). Short payloads are padded with 0x00 and counted in
    ``meta["padded_frames"]``; a frame that cannot be decoded is skipped and counted in
    ``meta["decode_errors"]`` (the first one logged)."""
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
    return t_rel[np.asarray(keep, dtype=np.int64)], {s: np.asarray(v, float) for s, v in cols.items()}


def _decode_frames(source: str, t_abs: np.ndarray, bus: np.ndarray, ids: np.ndarray,
                   payloads: Sequence[bytes], dbcs: list[tuple[Path, Any]], plans: list[_Plan],
                   channel_map: ChannelMap, buses: Sequence[str] | None, fmt: str) -> RawLog:
    """Shared core of :func:`read_candump` and :func:`read_can_arrays` (see the module docstring)."""
    if channel_map.uses_extras():
        raise CanReadError(f"{source}: channel map {channel_map.name!r} derives or gates channel(s) "
                           f"{channel_map.uses_extras()} (derive / valid_if): the CAN reader does not support that "
                           f"yet; decode to CSV / Parquet first or map the signals directly")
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
        return _frames_of(source, allowed, ids, bus, msg, want_bus, canon, src_text)

    def decode(msg: Any, want_bus: str | None, idx: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        key = (msg.name, want_bus)             # a message read by several channels is decoded once
        if key not in cache:
            cache[key] = _decode_message(source, msg, idx, payloads, t_rel, meta)
        return cache[key]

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
