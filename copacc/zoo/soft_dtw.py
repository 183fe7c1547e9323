"""Soft-DTW (Cuturi & Blondel 2017) and the soft-DTW divergence (Blondel et al. 2021) in torch.

The differentiable alignment loss behind ``Cnn1dDecoder(loss="soft_dtw")``
(:mod:`copacc.zoo.cnn_decoder`, which re-exports both functions). The hard minimum of the DTW recursion
is replaced by ``softmin_gamma(a) = -gamma log sum exp(-a / gamma)``; the forward recursion and its
analytic gradient run over anti-diagonals, vectorised over the batch, in float64.

:func:`soft_dtw`
    Soft-DTW value between batches of 1-D sequences x (B, n) and y (B, m) -> (B,).
:func:`soft_dtw_divergence`
    ``sdtw(x, y) - (sdtw(x, x) + sdtw(y, y)) / 2``: zero for ``x == y`` and non-negative.
:data:`SOFT_DTW_GAMMA`
    The smoothing used by the decoder's loss (0.1, standardised units squared).

Examples
--------
>>> import torch
>>> x = torch.tensor([[0.0, 0.0, 1.0, 2.0]])
>>> y = torch.tensor([[0.0, 1.0, 2.0, 2.0]])                      # x one step earlier
>>> float(((x - y) ** 2).sum()), abs(float(soft_dtw(x, y, gamma=1e-3)[0])) < 1e-2   # squared error, ~DTW
(2.0, True)
>>> float(soft_dtw_divergence(x, x)[0]), float(soft_dtw_divergence(x, y)[0]) > 0
(0.0, True)
"""

from __future__ import annotations

import math

import torch

__all__ = ["soft_dtw", "soft_dtw_divergence", "SOFT_DTW_GAMMA"]

SOFT_DTW_GAMMA = 0.1
"""Smoothing of the soft-DTW loss, in units of the standardised residual squared."""


class _SoftDTW(torch.autograd.Function):
    """Soft-DTW value R[n, m] from a cost tensor D (B, n, m), with the analytic gradient.

    Forward: the soft-min recursion of Cuturi & Blondel (2017), Algorithm 1; backward: their
    Algorithm 2 (the expected alignment matrix E = dR[n, m] / dD). Both run over anti-diagonals,
    vectorised over the batch and the cells of a diagonal, in float64. The (n+2) x (m+2) padded
    matrices are stored *skewed*, ``S[:, d, i] = M[:, i, d - i]`` (diagonal d = i + j), so that each
    anti-diagonal and its neighbours are contiguous slices.
    """

    @staticmethod
    def forward(ctx, D: torch.Tensor, gamma: float) -> torch.Tensor:  # D (B, n, m)
        B, n, m = D.shape
        Dp = torch.zeros((B, n + 2, m + 2), dtype=torch.float64)       # (B, n+2, m+2) padded costs
        Dp[:, 1:n + 1, 1:m + 1] = D.detach().to(torch.float64)
        I = torch.arange(n + 2)[None, :]                                # noqa: E741 - (1, n+2) row i
        J = torch.arange(n + m + 3)[:, None] - I                        # (n+m+3, n+2) column j = d - i
        inside = (J >= 0) & (J <= m + 1)
        Dd = Dp[:, I, J.clamp(0, m + 1)] * inside                       # (B, n+m+3, n+2) skewed costs
        Rd = torch.full((B, n + m + 3, n + 2), math.inf, dtype=torch.float64)  # (B, n+m+3, n+2) skewed R
        Rd[:, 0, 0] = 0.0                                               # R[0, 0] = 0
        for d in range(2, n + m + 1):
            lo, hi = max(1, d - m), min(n, d - 1)                       # cells i = lo..hi, j = d - i
            r0 = Rd[:, d - 2, lo - 1:hi]                                # R[i-1, j-1]   (B, c)
            r1 = Rd[:, d - 1, lo - 1:hi]                                # R[i-1, j]     (B, c)
            r2 = Rd[:, d - 1, lo:hi + 1]                                # R[i, j-1]     (B, c)
            rmin = torch.minimum(torch.minimum(r0, r1), r2)             # (B, c), finite
            s = (torch.exp((rmin - r0) / gamma) + torch.exp((rmin - r1) / gamma)
                 + torch.exp((rmin - r2) / gamma))                      # (B, c), in [1, 3]
            Rd[:, d, lo:hi + 1] = Dd[:, d, lo:hi + 1] + rmin - gamma * torch.log(s)  # softmin
        ctx.save_for_backward(Dd, Rd)
        ctx.gamma, ctx.nm, ctx.dtype = gamma, (n, m), D.dtype
        return Rd[:, n + m, n].to(D.dtype)                              # (B,) R[n, m]

    @staticmethod
    def backward(ctx, grad_out: torch.Tensor):  # grad_out (B,)
        Dd, Rd = ctx.saved_tensors
        gamma, (n, m) = ctx.gamma, ctx.nm
        Rd = Rd.clone()
        Rd[:, n + 1:, n + 1] = -math.inf                                # row i = n + 1
        i_all = torch.arange(n + 2)
        Rd[:, i_all + m + 1, i_all] = -math.inf                         # column j = m + 1
        Rd[:, n + m + 2, n + 1] = Rd[:, n + m, n]                       # R[n+1, m+1] = R[n, m]
        Ed = torch.zeros_like(Rd)                                       # (B, n+m+3, n+2) skewed E
        Ed[:, n + m + 2, n + 1] = 1.0
        for d in range(n + m, 1, -1):
            lo, hi = max(1, d - m), min(n, d - 1)
            r = Rd[:, d, lo:hi + 1]                                     # R[i, j]        (B, c)
            s1, s0 = slice(lo + 1, hi + 2), slice(lo, hi + 1)
            a = torch.exp((Rd[:, d + 1, s1] - r - Dd[:, d + 1, s1]) / gamma)  # via (i+1, j)
            b = torch.exp((Rd[:, d + 1, s0] - r - Dd[:, d + 1, s0]) / gamma)  # via (i, j+1)
            c = torch.exp((Rd[:, d + 2, s1] - r - Dd[:, d + 2, s1]) / gamma)  # via (i+1, j+1)
            Ed[:, d, s0] = Ed[:, d + 1, s1] * a + Ed[:, d + 1, s0] * b + Ed[:, d + 2, s1] * c
        I = torch.arange(1, n + 1)[:, None]                             # noqa: E741 - (n, 1)
        Jg = torch.arange(1, m + 1)[None, :]                            # (1, m)
        grad_D = Ed[:, I + Jg, I] * grad_out.to(torch.float64)[:, None, None]  # (B, n, m)
        return grad_D.to(ctx.dtype), None


def soft_dtw(x: torch.Tensor, y: torch.Tensor, gamma: float = SOFT_DTW_GAMMA) -> torch.Tensor:
    """Soft-DTW (Cuturi & Blondel 2017) between batches of 1-D sequences, differentiable in torch.

    The cost of aligning ``x[b, i]`` with ``y[b, j]`` is ``(x[b, i] - y[b, j]) ** 2``; the hard
    minimum of the DTW recursion is replaced by ``softmin_gamma(a) = -gamma log sum exp(-a / gamma)``,
    so ``soft_dtw -> DTW`` as ``gamma -> 0`` (from below: ``DTW - gamma log(#paths) <= soft_dtw <=
    DTW``). Forward and (analytic) backward recursions run over the ``n + m - 1`` anti-diagonals,
    each vectorised over the batch (:class:`_SoftDTW`); O(n m) work per pair, float64 inside.

    Parameters
    ----------
    x : Tensor of shape (B, n)
    y : Tensor of shape (B, m)
    gamma : float
        Smoothing, > 0.

    Returns
    -------
    Tensor of shape (B,)

    Examples
    --------
    >>> import torch
    >>> x, y = torch.tensor([[0.0, 2.0]]), torch.tensor([[1.0]])
    >>> round(float(soft_dtw(x, y, gamma=1e-3)[0]), 3)  # the only path costs 1 + 1
    2.0
    """
    if x.ndim != 2 or y.ndim != 2 or x.shape[0] != y.shape[0]:
        raise ValueError(f"soft_dtw expects x (B, n) and y (B, m); got {tuple(x.shape)} and {tuple(y.shape)}")
    if not gamma > 0:
        raise ValueError(f"gamma must be > 0; got {gamma}")
    D = (x[:, :, None] - y[:, None, :]) ** 2                    # (B, n, m) pairwise costs
    return _SoftDTW.apply(D, float(gamma))                      # (B,)


def soft_dtw_divergence(x: torch.Tensor, y: torch.Tensor, gamma: float = SOFT_DTW_GAMMA) -> torch.Tensor:
    """Soft-DTW divergence ``sdtw(x, y) - (sdtw(x, x) + sdtw(y, y)) / 2`` (Blondel et al. 2021), (B,).

    Unlike plain soft-DTW it is zero for ``x == y`` and non-negative, so its minimiser is the
    target itself; :class:`~copacc.zoo.cnn_decoder.Cnn1dDecoder` uses it (divided by the length) as its
    ``"soft_dtw"`` loss. The three soft-DTW terms run as one batched recursion.

    Examples
    --------
    >>> import torch
    >>> x = torch.sin(torch.linspace(0, 3, 20))[None, :]
    >>> abs(float(soft_dtw_divergence(x, x)[0])) < 1e-5
    True
    """
    B = x.shape[0]
    both = soft_dtw(torch.cat([x, x, y]), torch.cat([y, x, y]), gamma)  # (3B,)
    return both[:B] - 0.5 * (both[B:2 * B] + both[2 * B:])
