"""Proper scores of predictive distributions, per event: CRPS, energy score, interval coverage and width.

For a model whose ``predict_dist`` returns a :class:`~copacc.zoo.distribution.ProfileDistribution`,
:func:`distribution_metrics` scores it on the observed profiles A (M, L), one value per event, under
the same names for every model (:data:`DIST_METRICS`):

* ``crps`` — the mean over the profile's points of the CRPS of each point's predictive marginal
  (closed form; m/s²; lower is better; for a point forecast it would be the MAE);
* ``energy`` — the energy score of the whole profile with the RMS norm (Monte Carlo with
  ``n_samples`` draws, seeded; m/s²; lower is better; sensitive to the independence of the points
  given the component that every copacc distribution assumes);
* ``coverage90`` — the share of the profile's points inside their central 90 % interval (a
  calibrated model averages 0.90 over events: nearest 0.90 is better);
* ``width90`` — the mean width of those intervals (m/s²; sharper is better *at* the nominal coverage).

:func:`reliability` gives the coverage at every level of :data:`RELIABILITY_LEVELS` (the reliability
diagram: empirical against nominal coverage), columns ``coverage50`` … ``coverage95``.

Examples
--------
>>> import numpy as np
>>> from copacc.zoo.distribution import gaussian
>>> d = gaussian(np.zeros((2, 3)), np.ones(3))
>>> m = distribution_metrics(np.zeros((2, 3)), d, random_state=0)
>>> sorted(m), m["coverage90"].tolist(), m["width90"].round(3).tolist()
(['coverage90', 'crps', 'energy', 'width90'], [1.0, 1.0], [3.29, 3.29])
>>> list(reliability(np.zeros((2, 3)), d))
['coverage50', 'coverage60', 'coverage70', 'coverage80', 'coverage90', 'coverage95']
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["DIST_METRICS", "RELIABILITY_LEVELS", "coverage_name", "distribution_metrics", "reliability",
           "ENERGY_SAMPLES"]

#: the per-event scores of a predictive distribution (columns of the predictions table, metric names)
DIST_METRICS = ("crps", "energy", "coverage90", "width90")
#: the nominal levels of the reliability diagram
RELIABILITY_LEVELS = (0.5, 0.6, 0.7, 0.8, 0.9, 0.95)
#: Monte Carlo draws per event for the energy score
ENERGY_SAMPLES = 100


def coverage_name(level: float) -> str:
    """``coverage90`` for 0.9: the column of the coverage at ``level`` (a whole percentage).

    >>> coverage_name(0.95), coverage_name(0.5)
    ('coverage95', 'coverage50')
    """
    pct = round(100 * float(level))
    if not 0 < pct < 100 or abs(100 * float(level) - pct) > 1e-9:
        raise ValueError(f"level must be a whole percentage in (0, 1), got {level!r}")
    return f"coverage{pct}"


def distribution_metrics(A: np.ndarray, dist: Any, random_state: Any = None,
                         n_samples: int = ENERGY_SAMPLES) -> dict[str, np.ndarray]:
    """The per-event scores of :data:`DIST_METRICS` (each (M,)) of ``dist`` at the observed ``A`` (M, L)."""
    A = np.asarray(A, float)
    lo, hi = dist.interval(0.9)                                   # (M, L) each
    return {"crps": dist.crps(A),
            "energy": dist.energy_score(A, n_samples=n_samples, random_state=random_state),
            "coverage90": ((A >= lo) & (A <= hi)).mean(axis=1),
            "width90": (hi - lo).mean(axis=1)}


def reliability(A: np.ndarray, dist: Any, levels: Sequence[float] = RELIABILITY_LEVELS) -> dict[str, np.ndarray]:
    """Per event, the coverage of the central interval at each of ``levels``: ``{coverage50: (M,), ...}``."""
    cov = dist.coverage(np.asarray(A, float), np.asarray(levels, float))      # (Q, M), one bisection
    return {coverage_name(q): c for q, c in zip(levels, cov)}
