"""DBC decoding of CAN frames: channel-map sources, DBC files, and frames decoded into canonical channels.

The source syntax of a CAN channel-map entry (``[BUS:]MESSAGE.SIGNAL[+...]``, ``radar:toyota_tracks``)
is described in :mod:`copacc.data.ingest.readers_can`; :func:`parse_can_source` parses it,
:func:`load_dbcs` loads the DBC files (cantools), and the decoding plan and frame decoder used by the
readers live here.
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
from typing import Any

import numpy as np

from copacc.data.ingest.can_lead import (
    _LEAD_DEFAULTS,
    _TRACK_SIGNALS,
    LEAD_CHANNELS,
    RADAR_TRACKS_SOURCE,
    TOYOTA_TRACK_MESSAGES,
)
from copacc.data.ingest.channel_map import ChannelMap, ChannelMapError

__all__ = ["CanReadError", "CanSource", "parse_can_source", "load_dbcs"]

_log = logging.getLogger("copacc.data.ingest.readers_can")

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
