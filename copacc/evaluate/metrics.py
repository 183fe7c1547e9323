"""Profile metrics: MSE, MAE, DTW distance, Pearson r, and errors of the kinematic descriptors.

Each function compares a true profile ``a`` with a predicted ``a_hat`` (both length L, m/s²) and has
a batched form over rows.

* ``mse = mean((a - a_hat)^2)`` (m²/s⁴), ``mae = mean(|a - a_hat|)`` (m/s²).
* ``dtw`` — dynamic-time-warping distance (Sakoe & Chiba) with the absolute difference as local
  cost, accumulated along the optimal path (steps (1,0), (0,1), (1,1), no window), in m/s² summed
  over the path: the paper's "accumulating point-wise acceleration differences along the normalized
  profiles".
* ``pearson`` — Pearson correlation coefficient (NaN if either profile is constant); its metric key
  is ``corr``.

Examples
--------
>>> import numpy as np
>>> dtw(np.array([0.0, 1.0, 2.0]), np.array([0.0, 0.0, 1.0, 2.0]))   # warps the repeated 0 for free
0.0
>>> round(pearson(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 4.0])), 4)
0.982
"""

from __future__ import annotations

import numpy as np

from copacc.data.profiles import descriptors

__all__ = ["mse", "mae", "dtw", "dtw_rows", "pearson", "profile_metrics", "PROFILE_METRICS"]

#: per-event metric keys; ``corr`` is Pearson's r (a key whose first letters differ from every other
#: metric's, so that truncated columns in the MLflow UI stay unambiguous)
PROFILE_METRICS = ("mse", "mae", "dtw", "corr", "peak_accel_err", "velocity_gained_err", "max_jerk_err")


def mse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean((np.asarray(a, float) - np.asarray(b, float)) ** 2))


def mae(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.abs(np.asarray(a, float) - np.asarray(b, float))))


def dtw(a: np.ndarray, b: np.ndarray) -> float:
    """DTW distance with |a_i - b_j| as local cost (O(len(a) * len(b)))."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    n, m = len(a), len(b)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0.0
    cost = np.abs(a[:, None] - b[None, :])
    for i in range(1, n + 1):
        prev, row, c = D[i - 1], D[i], cost[i - 1]
        diag_up = np.minimum(prev[:-1], prev[1:]) + c        # from (i-1, j-1) or (i-1, j)
        acc = row[0]
        for j in range(1, m + 1):                             # then (i, j-1) sequentially
            acc = min(diag_up[j - 1], acc + c[j - 1])
            row[j] = acc
    return float(D[n, m])


def dtw_rows(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """:func:`dtw` of each row pair of ``A`` ``(N, n)`` and ``B`` ``(N, m)`` -> ``(N,)``, the same values.

    The cumulative cost is filled one anti-diagonal ``i + j = d`` at a time, vectorised over the rows
    and the diagonal's cells (each cell needs only the two previous diagonals); ``min`` commutes with
    adding the local cost, so every value equals the row-by-row recursion's exactly.
    """
    A, B = np.asarray(A, float), np.asarray(B, float)
    N, n = A.shape
    m = B.shape[1]
    if N == 0:
        return np.zeros(0)
    cost = np.abs(A[:, :, None] - B[:, None, :])               # (N, n, m)
    D = np.full((N, n + 1, m + 1), np.inf)
    D[:, 0, 0] = 0.0
    for d in range(2, n + m + 1):
        i = np.arange(max(1, d - m), min(n, d - 1) + 1)      # cells (i, d - i) with 1 <= i <= n, 1 <= j <= m
        j = d - i
        best = np.minimum(np.minimum(D[:, i - 1, j - 1], D[:, i - 1, j]), D[:, i, j - 1])
        D[:, i, j] = best + cost[:, i - 1, j - 1]
    return D[:, n, m].copy()


def pearson(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.std() == 0 or b.std() == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def profile_metrics(A: np.ndarray, A_hat: np.ndarray, durations_s: np.ndarray) -> dict[str, np.ndarray]:
    """Per-event metrics (each an array over rows): the four profile metrics and the absolute errors of
    peak acceleration (m/s²), velocity gained (m/s) and maximum jerk (m/s³), in physical time."""
    A, A_hat = np.asarray(A, float), np.asarray(A_hat, float)
    out = {"mse": np.array([mse(a, b) for a, b in zip(A, A_hat)]),
           "mae": np.array([mae(a, b) for a, b in zip(A, A_hat)]),
           "dtw": dtw_rows(A, A_hat),
           "corr": np.array([pearson(a, b) for a, b in zip(A, A_hat)])}
    dt = [descriptors(a, d) for a, d in zip(A, durations_s)]
    dh = [descriptors(b, d) for b, d in zip(A_hat, durations_s)]
    out["peak_accel_err"] = np.array([abs(x["peak_accel"] - y["peak_accel"]) for x, y in zip(dt, dh)])
    out["velocity_gained_err"] = np.array([abs(x["velocity_gained"] - y["velocity_gained"]) for x, y in zip(dt, dh)])
    out["max_jerk_err"] = np.array([abs(x["max_jerk"] - y["max_jerk"]) for x, y in zip(dt, dh)])
    return out
