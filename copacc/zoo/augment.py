"""Training-time augmentation of residual curves: smooth temporal warping, then Gaussian noise (numpy only).

The paper trains its 1D-CNN residual decoder on augmented copies of the training residuals
(Gaussian noise and temporal warping); :class:`~copacc.zoo.cnn_decoder.Cnn1dDecoder` draws fresh copies
every epoch from the training part only, never from its validation part and never in ``predict``.
This module does not import torch (:mod:`copacc.zoo.decoders` and :mod:`copacc.zoo.cnn_decoder`
re-export :func:`augment_residuals`).

:func:`augment_residuals`
    ``n_copies`` augmented copies of each row of R (N, L) -> (n_copies * N, L), block-wise.
``_random_warps``
    The smooth, strictly increasing, end-point preserving time axes behind the warping.

Examples
--------
>>> import numpy as np
>>> R = np.linspace(0.0, 1.0, 10)[None, :]
>>> A = augment_residuals(R, np.random.default_rng(0), noise_std=0.0, warp_max=0.0, n_copies=2)
>>> A.shape, bool(np.allclose(A, R))                             # no warp, no noise: exact copies
((2, 10), True)
"""

from __future__ import annotations

from numbers import Integral

import numpy as np

__all__ = ["augment_residuals"]


def _random_warps(n: int, L: int, rng: np.random.Generator, max_disp: float) -> np.ndarray:
    """``n`` smooth, strictly increasing time axes ``t + d(t)`` on [0, L-1], shape (n, L).

    Each displacement ``d`` is a random combination of the first three sine modes (zero at both
    ends, so the end points stay), scaled to a maximal displacement drawn uniformly in
    [0, max_disp] samples, and shrunk further where needed so that the warped axis keeps a slope
    >= 0.1 (strictly monotone).
    """
    t = np.arange(L, dtype=np.float64)                          # (L,) sample index
    if L < 3 or max_disp <= 0 or n == 0:
        return np.broadcast_to(t, (n, L)).copy()
    k = np.arange(1, 4)                                         # (3,) sine modes
    modes = np.sin(np.pi * k[:, None] * t[None, :] / (L - 1))   # (3, L)
    c = rng.normal(size=(n, 3)) / k                             # (n, 3) smoother modes dominate
    d = c @ modes                                               # (n, L) displacement, samples
    d[:, [0, -1]] = 0.0                                         # exact zeros at the ends
    amp = np.abs(d).max(axis=1)                                 # (n,)
    target = rng.uniform(0.0, max_disp, size=n)                 # (n,) drawn maximal displacement
    d *= np.divide(target, amp, out=np.zeros(n), where=amp > 0)[:, None]
    steepest = np.minimum(np.diff(d, axis=1).min(axis=1), 0.0)  # (n,) most negative slope d'(t)
    shrink = np.where(steepest < -0.9, 0.9 / np.maximum(-steepest, 1e-12), 1.0)  # keep 1 + d' >= 0.1
    return t[None, :] + d * shrink[:, None]


def augment_residuals(R: np.ndarray, rng: np.random.Generator, noise_std: float, warp_max: float,
                      n_copies: int) -> np.ndarray:
    """Augmented copies of residual curves: temporal warping, then additive Gaussian noise.

    Each of the ``n_copies`` copies of each row of ``R`` is (1) resampled on a random smooth
    monotone time warp ``t + d(t)`` of its L samples (``np.interp``), with both ends fixed and
    maximal displacement ``|d| <= warp_max * L`` samples, then (2) perturbed with i.i.d. Gaussian
    noise of standard deviation ``noise_std`` (same unit as ``R``, m/s^2). The input is not
    modified. Used by ``Cnn1dDecoder.fit`` on the training part only.

    Parameters
    ----------
    R : ndarray of shape (N, L)
        Residual curves (m/s^2).
    rng : numpy.random.Generator
        Source of randomness; the output is a deterministic function of ``R`` and its state.
    noise_std : float
        Absolute noise standard deviation (m/s^2), >= 0.
    warp_max : float
        Maximal time displacement as a fraction of L, in [0, 0.5).
    n_copies : int
        Copies per row, >= 0.

    Returns
    -------
    ndarray of shape (n_copies * N, L)
        Copy ``c`` of row ``i`` is row ``c * N + i`` (copies stacked block-wise).

    Examples
    --------
    >>> import numpy as np
    >>> R = np.sin(np.linspace(0, np.pi, 50))[None, :].repeat(3, axis=0)
    >>> A = augment_residuals(R, np.random.default_rng(0), noise_std=0.0, warp_max=0.1, n_copies=2)
    >>> A.shape, bool(np.allclose(A[:, [0, -1]], R[0, [0, -1]])), bool(A.max() <= R.max())
    ((6, 50), True, True)
    """
    R = np.asarray(R, dtype=np.float64)
    if R.ndim != 2:
        raise ValueError(f"R must be 2-D (N, L); got shape {R.shape}")
    if not (isinstance(n_copies, Integral) and n_copies >= 0):
        raise ValueError(f"n_copies must be a non-negative integer; got {n_copies!r}")
    if not noise_std >= 0:
        raise ValueError(f"noise_std must be >= 0; got {noise_std}")
    if not 0 <= warp_max < 0.5:
        raise ValueError(f"warp_max must be in [0, 0.5); got {warp_max}")
    N, L = R.shape
    out = np.empty((n_copies * N, L))
    t = np.arange(L, dtype=np.float64)
    warps = _random_warps(n_copies * N, L, rng, warp_max * L)  # (n_copies * N, L) warped time axes
    for row, w in enumerate(warps):
        out[row] = np.interp(w, t, R[row % N])                  # resample on the warped axis
    if noise_std > 0 and out.size:
        out += rng.normal(0.0, noise_std, size=out.shape)
    return out
