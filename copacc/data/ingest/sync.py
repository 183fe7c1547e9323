"""Synchronisation of multi-rate channels onto one timebase (default 50 Hz).

Continuous channels are interpolated linearly between their two neighbouring samples; discrete
channels take the value of the nearest sample in time (nearest neighbour), so they only ever hold
values they had. Nothing is extrapolated: grid times before a channel's first or after its last
sample are NaN, and so is every grid time inside a *gap* — two consecutive samples further apart
than ``max_gap_s``. Gaps are returned, so that events touching them can be reported and skipped.

Time is handled before anything reads it. Per channel: samples with a non-finite timestamp are
dropped and counted; timestamps that are not strictly increasing are **fixed with a warning** (put
in time order, stable; of duplicated timestamps the last sample is kept); only then are the spans
computed. A **time-scale check** stops with :class:`TimeScaleError` when the fastest channel's median
sample period is longer than :data:`MAX_PERIOD_S` or shorter than :data:`MIN_PERIOD_S`, or the log
spans more than :data:`MAX_SPAN_S` — the signature of ms timestamps declared as s (or the reverse)
in the channel map's ``time_unit``.

Values are checked like timestamps. A NaN / inf value is a **missing sample** (dropped and counted;
a run of them longer than the gap limit is a gap like any other), except in a channel whose NaN
means *absent* (the radar channels: "no target"; see ``nan`` in
:mod:`copacc.data.ingest.channel_map`), where NaN is kept as a value. Discrete channels are checked
against their enumeration (:mod:`copacc.data.channels`): a value outside it (``acc_state`` = 7) is a
missing sample too, counted and reported. A channel whose first (last) sample is later (earlier)
than the log's span by more than its gap limit has a gap there. Every fix is logged and listed in
:attr:`SyncFrame.fixes`.

Examples
--------
>>> import numpy as np
>>> from copacc.data.ingest.raw import RawLog
>>> log = RawLog("demo", {"speed": (np.array([0.0, 1.0]), np.array([10.0, 20.0]))})
>>> sf = synchronise(log, rate_hz=4.0, max_gap_s=2.0)
>>> sf.t.tolist(), sf.data["speed"].tolist()
([0.0, 0.25, 0.5, 0.75, 1.0], [10.0, 12.5, 15.0, 17.5, 20.0])
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from copacc.data.channels import CHANNELS
from copacc.data.ingest.channel_map import NAN_ABSENT_CHANNELS
from copacc.data.ingest.raw import RawLog

__all__ = ["Gap", "SyncFrame", "TimeScaleError", "synchronise", "resample_channel", "MAX_PERIOD_S",
           "MIN_PERIOD_S", "MAX_SPAN_S"]

_log = logging.getLogger(__name__)

#: The fastest channel of a vehicle log samples at least every 2 s (speed, IMU: 10-100 Hz) ...
MAX_PERIOD_S = 2.0
#: ... and no faster than 10 kHz.
MIN_PERIOD_S = 1e-4
#: One log covers at most a day.
MAX_SPAN_S = 86_400.0


class TimeScaleError(ValueError):
    """Timestamps whose scale cannot be right (names the file, the channel and the configured unit)."""


@dataclass(frozen=True)
class Gap:
    """A stretch without samples longer than the gap limit (or outside a channel's span)."""

    channel: str
    t_start: float
    t_end: float


@dataclass
class SyncFrame:
    """Channels on one timebase.

    Attributes
    ----------
    t : ndarray (N,)
        Grid times, s.
    data : dict[str, ndarray (N,)]
        One array per canonical channel (float64; NaN where no data).
    gaps : list[Gap]
        Gaps longer than the limit, per channel.
    fixes : list[str]
        Timestamp problems that were fixed, in words.
    source : str
        The log the frame came from.
    rate_hz : float
        Grid rate.
    span_s : (float, float) or None
        First and last time of the whole grid; the frame holds only the grid points inside
        ``windows`` when :func:`synchronise` was given some (None: ``t[0], t[-1]``).
    """

    t: np.ndarray
    data: dict[str, np.ndarray]
    gaps: list[Gap] = field(default_factory=list)
    fixes: list[str] = field(default_factory=list)
    source: str = ""
    rate_hz: float = 50.0
    span_s: tuple[float, float] | None = None

    @property
    def span(self) -> tuple[float, float]:
        """First and last time of the whole grid (s)."""
        return self.span_s if self.span_s is not None else (float(self.t[0]), float(self.t[-1]))

    def to_frame(self) -> pd.DataFrame:
        """The frame as a DataFrame indexed by time (s)."""
        return pd.DataFrame(self.data, index=pd.Index(self.t, name="t"))

    def gaps_in(self, t0: float, t1: float, channels: list[str] | None = None) -> list[Gap]:
        """Gaps of ``channels`` (default: all) that overlap [t0, t1]."""
        return [g for g in self.gaps if (channels is None or g.channel in channels)
                and g.t_start < t1 and g.t_end > t0]


def _clean(t: np.ndarray, v: np.ndarray, name: str, source: str, fixes: list[str],
           nan_absent: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """One channel's samples in time order, without bad stamps, and with its missing values removed."""
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    if t.shape != v.shape or t.ndim != 1:
        raise ValueError(f"{source}: channel {name!r}: timestamps {t.shape} and values {v.shape} must be 1-D and equal")
    ok = np.isfinite(t)
    if not ok.all():
        fixes.append(f"{name}: dropped {int((~ok).sum())} samples with non-finite timestamps")
        t, v = t[ok], v[ok]
    d = np.diff(t)
    if len(d) and not np.all(d > 0):
        n_back = int((d < 0).sum())
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        keep = np.append(t[1:] != t[:-1], True)          # of equal timestamps keep the last
        n_dup = int((~keep).sum())
        t, v = t[keep], v[keep]
        msg = f"{name}: {n_back} backwards step(s) re-ordered, {n_dup} duplicated timestamp(s) dropped (kept last)"
        fixes.append(msg)
        _log.warning("%s: %s", source, msg)
    if nan_absent:
        inf = np.isinf(v)
        if inf.any():
            v = np.where(inf, np.nan, v)
            fixes.append(f"{name}: {int(inf.sum())} infinite value(s) read as absent (NaN)")
    else:
        bad = ~np.isfinite(v)
        if bad.any():
            t, v = t[~bad], v[~bad]
            msg = (f"{name}: {int(bad.sum())} NaN/inf value(s) read as missing samples (a run longer than the gap "
                   f"limit is a data gap)")
            fixes.append(msg)
            _log.warning("%s: %s", source, msg)
    spec = CHANNELS.get(name)
    if spec is not None and spec.kind == "discrete" and spec.values and len(v):
        if name == "lane_id":                              # an open enumeration: any lane index >= 0
            out = (v < 0) | (v != np.round(v))
            what = "a non-negative integer lane index"
        else:
            out = ~np.isin(v, list(spec.values))
            what = f"one of {sorted(spec.values)}"
        if out.any():
            vals = sorted(set(v[out].tolist()))[:5]
            t, v = t[~out], v[~out]
            msg = (f"{name}: {int(out.sum())} sample(s) with value(s) {vals} outside the enumeration (expected "
                   f"{what}) read as missing samples")
            fixes.append(msg)
            _log.warning("%s: %s", source, msg)
    return t, v


class _SharedTimes:
    """What is computed from a channel's timestamps, once for every channel with the same ones (a message
    group's: equal arrays, whatever object holds them)."""

    def __init__(self) -> None:
        self._seen: list[tuple[np.ndarray, Any]] = []

    def get(self, t: np.ndarray, compute: Any) -> Any:
        for u, value in self._seen:
            if u is t or (len(u) == len(t) and (not len(t) or (u[0] == t[0] and u[-1] == t[-1]))
                          and np.array_equal(u, t)):
                return value
        value = compute()
        self._seen.append((t, value))
        return value


def _period(times: _SharedTimes, t: np.ndarray) -> float:
    """The median sample period of timestamps ``t`` (computed once per distinct array of ``times``)."""
    return times.get(t, lambda: float(np.median(np.diff(t))) if len(t) > 1 else 0.0)


def _check_time_scale(log: RawLog, cleaned: dict[str, tuple[np.ndarray, np.ndarray]], rate_hz: float,
                      times: _SharedTimes | None = None) -> None:
    """Stop when the timestamps cannot be in seconds (see the module docstring)."""
    unit = log.meta.get("time_unit", "s")
    where = f"the channel map's time_unit = {unit!r}" + (f" (map {log.meta['channel_map']!r})"
                                                          if log.meta.get("channel_map") else "")
    times = times if times is not None else _SharedTimes()
    periods = {c: _period(times, t) for c, (t, _) in cleaned.items() if len(t) > 2}
    if periods:
        ch = min(periods, key=periods.get)
        p = periods[ch]
        if p > MAX_PERIOD_S:
            raise TimeScaleError(f"{log.source}: the fastest channel, {ch!r}, has a median sample period of {p:g} s "
                                 f"(expected <= {MAX_PERIOD_S:g} s for a vehicle log): are the timestamps in ms "
                                 f"while {where} says otherwise?")
        if p < MIN_PERIOD_S:
            raise TimeScaleError(f"{log.source}: the fastest channel, {ch!r}, has a median sample period of {p:g} s "
                                 f"(expected >= {MIN_PERIOD_S:g} s): are the timestamps in s while {where} says "
                                 f"a smaller unit?")
    spans = [(float(t[0]), float(t[-1])) for t, _ in cleaned.values() if len(t)]
    if spans:
        lo, hi = min(a for a, _ in spans), max(b for _, b in spans)
        if hi - lo > MAX_SPAN_S:
            raise TimeScaleError(f"{log.source}: the log spans {hi - lo:.4g} s ({(hi - lo) / 3600:.3g} h; expected at "
                                 f"most {MAX_SPAN_S:g} s, one day, = {int(MAX_SPAN_S * rate_hz)} grid points at "
                                 f"{rate_hz:g} Hz): timestamps in the wrong unit ({where})?")


def _positions(t: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, ...]:
    """Where each grid point falls among the samples ``t`` (len >= 2): left / right sample, their times,
    and whether it is inside [t[0], t[-1]] — shared by every channel with the same timestamps."""
    j = np.searchsorted(t, grid, side="right")          # t[j-1] <= g < t[j]
    inside = (grid >= t[0]) & (grid <= t[-1])
    jl = np.clip(j - 1, 0, len(t) - 1)
    jr = np.clip(j, 0, len(t) - 1)
    at_end = grid == t[-1]
    jl = np.where(at_end, len(t) - 1, jl)
    jr = np.where(at_end, len(t) - 1, jr)
    return inside, jl, jr, t[jl], t[jr]


def resample_channel(t: np.ndarray, v: np.ndarray, grid: np.ndarray, kind: str,
                     max_gap_s: float, positions: tuple[np.ndarray, ...] | None = None
                     ) -> tuple[np.ndarray, list[tuple[float, float]]]:
    """Resample one channel (strictly increasing ``t``) onto ``grid``; return values and gaps.

    Linear for ``kind == "continuous"`` (NaN samples propagate to their neighbourhood), nearest
    neighbour for ``"discrete"``. Grid points outside [t[0], t[-1]] or inside a gap are NaN.
    ``positions``: :func:`_positions` of ``t`` on ``grid``, when several channels share ``t``.
    """
    out = np.full(len(grid), np.nan)
    gaps: list[tuple[float, float]] = []
    if len(t) == 0:
        return out, [(float(grid[0]), float(grid[-1]))] if len(grid) else []
    if len(t) == 1:
        hit = np.isclose(grid, t[0], atol=1e-9)
        out[hit] = v[0]
        return out, gaps
    inside, jl, jr, tl, tr = _positions(t, grid) if positions is None else positions
    span = tr - tl
    if kind == "discrete":
        pick = np.where((grid - tl) <= (tr - grid), jl, jr)
        vals = v[pick]
    else:
        w = np.where(span > 0, (grid - tl) / np.where(span > 0, span, 1.0), 0.0)
        vals = np.where(w == 0.0, v[jl], np.where(w == 1.0, v[jr], (1 - w) * v[jl] + w * v[jr]))
    bad = span > max_gap_s
    out[inside & ~bad] = vals[inside & ~bad]
    big = np.flatnonzero(np.diff(t) > max_gap_s)
    gaps = [(float(t[i]), float(t[i + 1])) for i in big]
    return out, gaps


def synchronise(log: RawLog, rate_hz: float = 50.0, max_gap_s: float = 0.5, t_start: float | None = None,
                t_end: float | None = None, channels: list[str] | None = None,
                gap_periods: float = 2.5, windows: list[tuple[float, float]] | None = None) -> SyncFrame:
    """Put every channel of ``log`` on one grid of ``rate_hz`` (see module docstring).

    Parameters
    ----------
    log : RawLog
        Canonical channels with their own timestamps.
    rate_hz : float
        Grid rate (Hz), > 0.
    max_gap_s : float
        Longer stretches without samples are not bridged (NaN, and listed in ``gaps``). For a slow
        channel the limit is ``max(max_gap_s, gap_periods * its median sample period)``, so a 1 Hz
        speed limit is not a gap by itself while a lost second of 100 Hz dynamics is.
    t_start, t_end : float, optional
        Grid span; default the span of all channels, grid aligned to multiples of 1 / rate_hz.
    channels : list of str, optional
        Channels to synchronise (default: all in the log).
    windows : list of (float, float), optional
        Keep only the grid points inside these time spans (s): the same values at the same points as
        the whole grid, computed for a fraction of it (an EventSet build needs the events' windows only).
        Gaps are those of the whole log; :attr:`SyncFrame.span` is the whole grid's.
    """
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be > 0, got {rate_hz}")
    if not max_gap_s > 0:
        raise ValueError(f"max_gap_s must be > 0, got {max_gap_s}")
    chans = channels or log.channels
    missing = [c for c in chans if c not in log.signals]
    if missing:
        raise KeyError(f"{log.source}: channels {missing} not in the log (has {log.channels})")
    absent = set(log.meta["nan_absent"]) if "nan_absent" in log.meta else set(NAN_ABSENT_CHANNELS)
    fixes: list[str] = []
    cleaned = {ch: _clean(*log.signals[ch], ch, log.source, fixes, ch in absent) for ch in chans}
    periods = _SharedTimes()                             # channels of one message group share their timestamps
    _check_time_scale(log, cleaned, rate_hz, periods)
    spans = [(float(t[0]), float(t[-1])) for t, _ in cleaned.values() if len(t)]
    if not spans:
        raise ValueError(f"{log.source}: no channel has a usable sample (channels {chans}; see the fixes: {fixes})")
    lo = min(a for a, _ in spans) if t_start is None else t_start
    hi = max(b for _, b in spans) if t_end is None else t_end
    k0, k1 = int(np.ceil(lo * rate_hz - 1e-9)), int(np.floor(hi * rate_hz + 1e-9))
    ks = np.arange(k0, k1 + 1)
    if windows is not None:
        keep = np.zeros(len(ks), bool)
        for a, b in windows:
            keep[max(0, int(np.ceil(a * rate_hz - 1e-9)) - k0): max(0, int(np.floor(b * rate_hz + 1e-9)) - k0 + 1)] = True
        ks = ks[keep]
    grid = ks / rate_hz
    g_lo, g_hi = k0 / rate_hz, k1 / rate_hz              # the whole grid's ends (edge gaps, the span)
    data, gaps = {}, []
    positions = _SharedTimes()
    for ch in chans:
        t, v = cleaned[ch]
        kind = CHANNELS[ch].kind if ch in CHANNELS else "continuous"
        period = _period(periods, t)
        pos = positions.get(t, lambda t=t: _positions(t, grid) if len(t) > 1 else None)
        limit = max(max_gap_s, gap_periods * period)
        data[ch], g = resample_channel(t, v, grid, kind, limit, pos)
        gaps += [Gap(ch, a, b) for a, b in g]
        if len(t) and k1 >= k0:                        # a channel that starts late / ends early: gaps at the edges
            if t[0] - g_lo > limit:
                gaps.append(Gap(ch, float(g_lo), float(t[0])))
            if g_hi - t[-1] > limit:
                gaps.append(Gap(ch, float(t[-1]), float(g_hi)))
    notes = log.meta.get("notes") or []
    fixes += [f"{k}: {v}" for k, v in notes.items()] if isinstance(notes, dict) else [str(n) for n in notes]
    return SyncFrame(grid, data, gaps, fixes, log.source, rate_hz, None if windows is None else (g_lo, g_hi))
