"""A raw log after reading and channel mapping: canonical channels, each with its own timestamps.

Examples
--------
>>> import numpy as np
>>> log = RawLog(source="demo.csv", signals={"speed": (np.array([0.0, 1.0]), np.array([10.0, 11.0]))})
>>> log.channels
['speed']
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["RawLog"]


@dataclass
class RawLog:
    """Canonical channels read from one log file.

    Attributes
    ----------
    source : str
        File (or files) the log came from; used in every error message.
    signals : dict[str, tuple[ndarray, ndarray]]
        ``canonical channel -> (t_s, values)``, times in s (float64), values in the canonical unit.
        Each channel keeps its own sampling times (multi-rate).
    meta : dict
        Free-form metadata (trip id, start time, reader notes).
    """

    source: str
    signals: dict[str, tuple[np.ndarray, np.ndarray]]
    meta: dict[str, object] = field(default_factory=dict)

    @property
    def channels(self) -> list[str]:
        return sorted(self.signals)

    def span(self) -> tuple[float, float]:
        """Earliest and latest finite timestamp over all channels (s), whatever the order of the samples.

        Raises ``ValueError`` naming the source when no channel has a finite timestamp.
        """
        ts = [np.asarray(t, float) for t, _ in self.signals.values()]
        ts = [t[np.isfinite(t)] for t in ts]
        ts = [t for t in ts if len(t)]
        if not ts:
            raise ValueError(f"{self.source}: no channel has a finite timestamp")
        return min(float(t.min()) for t in ts), max(float(t.max()) for t in ts)
