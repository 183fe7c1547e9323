"""Summary tables of a twin data set: events per trip and mode, durations, peak acceleration by intent.

Examples
--------
>>> import pandas as pd
>>> ev = pd.DataFrame({"trip": ["a", "a", "b"], "trip_type": ["manual", "manual", "shared"],
...                    "mode": ["manual", "manual", "override"], "duration_s": [10.0, 12.0, 8.0],
...                    "intent": ["flying", "moderate", "aggressive"], "peak_accel_mps2": [0.2, 0.9, 1.5],
...                    "amplitude_mps2": [0.15, 0.9, 1.6], "speed_t0_mps": [33.0, 30.0, 25.0],
...                    "gap_t0_m": [80.0, 50.0, 40.0], "urgency": [0.1, 0.6, 1.2]})
>>> int(summarize_events(ev)["events_by_trip"].loc["a", "manual"])
2
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from copacc.data.twin.config import INTENTS

__all__ = ["summarize_events", "render_summary", "markdown_table", "MODES"]

#: Event modes, in the paper's vocabulary.
MODES: tuple[str, ...] = ("forced_acc", "manual", "override", "accepted_acc")


def _round(df: pd.DataFrame, decimals: int | None) -> pd.DataFrame:
    return df if decimals is None else df.round(decimals)


def _stats(df: pd.DataFrame, by: str, col: str, order: tuple[str, ...], decimals: int | None = 3) -> pd.DataFrame:
    g = df.groupby(by)[col]
    out = pd.DataFrame({"n": g.size(), "mean": g.mean(), "sd": g.std(), "min": g.min(), "median": g.median(),
                        "max": g.max()})
    return _round(out.reindex([k for k in order if k in out.index]), decimals)


def _peak_by_intent(events: pd.DataFrame, decimals: int | None = 3) -> pd.DataFrame:
    """Realised peak acceleration of the events the driver executed (manual, override), by intent."""
    own = events[events["mode"].isin(["manual", "override"])]
    out = _stats(own, "intent", "peak_accel_mps2", INTENTS, decimals)
    out["desired_peak_mean"] = _round(own.groupby("intent")["amplitude_mps2"].mean().reindex(out.index), decimals)
    return out


def summarize_events(events: pd.DataFrame, decimals: int | None = 3) -> dict[str, pd.DataFrame]:
    """Tables describing a twin event table (``truth/events.parquet``).

    Returns
    -------
    dict
        ``events_by_trip`` (trip x mode counts with totals), ``duration_by_mode`` (s),
        ``peak_accel_by_intent`` (realised peak of the action window of the events the driver executed,
        manual and override, and the mean desired peak, m/s²),
        ``context_by_mode`` (medians of speed and gap at t0 and of the urgency). Floats are rounded to
        ``decimals`` (2 for the context medians; ``None``: unrounded, for comparisons within a tolerance).
    """
    counts = pd.crosstab(events["trip"], events["mode"])
    counts = counts.reindex(columns=[m for m in MODES if m in counts.columns], fill_value=0)
    counts["total"] = counts.sum(axis=1)
    types = events.groupby("trip")["trip_type"].first()
    counts.insert(0, "trip_type", types)
    total = counts.drop(columns="trip_type").sum()
    counts.loc["all"] = ["", *total.tolist()]
    ctx = events.assign(speed_t0_kmh=events["speed_t0_mps"] * 3.6)
    context = ctx.groupby("mode")[["speed_t0_kmh", "gap_t0_m", "urgency"]].median()
    context = _round(context.reindex([m for m in MODES if m in context.index]), None if decimals is None else 2)
    return {
        "events_by_trip": counts,
        "duration_by_mode": _stats(events, "mode", "duration_s", MODES, decimals),
        "peak_accel_by_intent": _peak_by_intent(events, decimals),
        "context_by_mode": context,
    }


def render_summary(tables: dict[str, pd.DataFrame], title: str = "twin data set", width: int | None = None) -> None:
    """Print the tables with rich (``width``: console width, default the terminal's)."""
    from rich.console import Console
    from rich.table import Table

    con = Console(width=width)
    captions = {
        "events_by_trip": "events per trip and mode",
        "duration_by_mode": "duration of the active passing phase by mode (s)",
        "peak_accel_by_intent": "peak acceleration in the action window by intent, manual + override events (m/s^2)",
        "context_by_mode": "context at t0 by mode (medians)",
        "counts_by_mode": "events per mode",
        "features_by_mode": "the 11 context features by mode (medians)",
        "realism": "twin vs reference driving data (copacc.data.twin.realism; sources in realism.csv)",
    }
    con.rule(f"[bold]{title}")
    for key, df in tables.items():
        tab = Table(title=captions.get(key, key), show_lines=False)
        tab.add_column(df.index.name or "")
        for c in df.columns:
            tab.add_column(str(c), justify="right")
        for idx, row in df.iterrows():
            tab.add_row(str(idx), *[_fmt(v) for v in row.tolist()])
        con.print(tab)


def _fmt(v: object) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if np.isnan(v) else f"{v:.3g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def markdown_table(df: pd.DataFrame) -> str:
    """``df`` (index dropped) as a Markdown table, numbers formatted as :func:`render_summary` does."""
    cols = list(df.columns)
    lines = ["| " + " | ".join(map(str, cols)) + " |", "|" + "---|" * len(cols)]
    for _, row in df.iterrows():
        lines.append("| " + " | ".join(_fmt(v).replace("|", "\\|") for v in row.tolist()) + " |")
    return "\n".join(lines) + "\n"
