"""The torch training loop shared by the zoo's iterative models (the CNN decoder, the MLP profile model).

* :func:`torch_threads` — run a block with ``n`` intra-op threads, restored afterwards (on these tiny
  batches one thread is fastest; two made a fit 30× slower on a busy 2-core machine).
* :func:`torch_fit_session` — threads, deterministic algorithms and a forked, seeded global RNG for
  the duration of a fit; yields the generator that shuffles the batches.
* :func:`sgd_epoch` — one pass of shuffled mini-batches; returns the mean training loss.
* :func:`train_early_stopping` — epochs with an optional validation loss: reports each epoch to
  :mod:`copacc.zoo.monitor` (pruning), keeps the best weights, stops after ``patience`` epochs
  without improvement, and loads the best weights at the end.

Examples
--------
>>> net = torch.nn.Linear(2, 1)
>>> x, y = torch.ones(8, 2), torch.zeros(8, 1)
>>> with torch_fit_session(seed=0, n_threads=1) as gen:
...     opt = torch.optim.SGD(net.parameters(), lr=0.1)
...     mse = lambda p, t: torch.mean((p - t) ** 2)
...     res = train_early_stopping(net, lambda epoch: sgd_epoch(net, opt, gen, 4, (x,), y, mse),
...                                lambda: mse(net(x), y), max_epochs=50, patience=3)
>>> res.n_epochs <= 50 and res.best_val < 1e-3
True
"""

from __future__ import annotations

import contextlib
import copy
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import torch
from torch import nn

from copacc.zoo.monitor import report

__all__ = ["torch_threads", "torch_fit_session", "sgd_epoch", "train_early_stopping", "EarlyStoppingResult"]


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """``torch.set_num_threads(max(1, n))`` for the block, the previous count restored afterwards."""
    prev = torch.get_num_threads()
    try:
        torch.set_num_threads(max(1, int(n)))
        yield
    finally:
        torch.set_num_threads(prev)


@contextlib.contextmanager
def torch_fit_session(seed: int, n_threads: int) -> Iterator[torch.Generator]:
    """Threads, deterministic algorithms and the global torch RNG (seeded with ``seed``) for one fit,
    all restored afterwards; yields a batch-shuffling generator seeded with ``seed``."""
    det_prev = torch.are_deterministic_algorithms_enabled()
    warn_prev = torch.is_deterministic_algorithms_warn_only_enabled()
    try:
        with torch_threads(n_threads):
            torch.use_deterministic_algorithms(True)
            with torch.random.fork_rng(devices=[]):              # global torch RNG restored afterwards
                torch.manual_seed(seed)
                yield torch.Generator().manual_seed(seed)
    finally:
        torch.use_deterministic_algorithms(det_prev, warn_only=warn_prev)


def sgd_epoch(net: nn.Module, opt: torch.optim.Optimizer, gen: torch.Generator, batch_size: int,
              inputs: tuple[torch.Tensor, ...], target: torch.Tensor,
              loss_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> float:
    """One epoch of shuffled mini-batches ``loss_fn(net(*inputs[b]), target[b])``; the mean loss."""
    net.train()
    n = len(target)
    perm = torch.randperm(n, generator=gen)
    total = 0.0
    for start in range(0, n, batch_size):
        b = perm[start:start + batch_size]
        opt.zero_grad()
        loss = loss_fn(net(*(t[b] for t in inputs)), target[b])
        loss.backward()
        opt.step()
        total += float(loss.detach()) * len(b)
    return total / n


@dataclass
class EarlyStoppingResult:
    """What :func:`train_early_stopping` ran: epochs, the best epoch and its validation loss
    (NaN without validation), and ``(train_loss, val_loss)`` per epoch."""

    n_epochs: int
    best_epoch: int
    best_val: float
    history: list[tuple[float, float]] = field(default_factory=list)


def train_early_stopping(net: nn.Module, train_epoch: Callable[[int], float],
                         val_loss: Callable[[], torch.Tensor] | None, max_epochs: int,
                         patience: int) -> EarlyStoppingResult:
    """Run ``train_epoch(epoch)`` for epochs 1..``max_epochs`` with early stopping on ``val_loss()``.

    Each epoch is reported to :func:`copacc.zoo.monitor.report` — the validation loss, or the
    training loss when ``val_loss`` is None (Optuna's pruners prune trials whose values are all
    NaN). With validation, the best epoch's weights are loaded into ``net`` at the end; without,
    training runs all ``max_epochs`` and the last epoch counts as the best.
    """
    has_val = val_loss is not None
    best_state = copy.deepcopy(net.state_dict())
    best_val, best_epoch, since_best, epoch = math.inf, 0, 0, 0
    history: list[tuple[float, float]] = []
    for epoch in range(1, max_epochs + 1):
        train_loss = train_epoch(epoch)
        if has_val:
            net.eval()
            with torch.no_grad():
                v = float(val_loss())
        else:
            v = math.nan
        history.append((train_loss, v))
        report(epoch, v if has_val else train_loss)
        if has_val:
            if v < best_val:
                best_val, best_epoch, since_best = v, epoch, 0
                best_state = copy.deepcopy(net.state_dict())
            else:
                since_best += 1
                if since_best >= patience:
                    break
    if has_val:
        net.load_state_dict(best_state)
    else:
        best_epoch = epoch
    return EarlyStoppingResult(epoch, best_epoch, best_val if has_val else math.nan, history)
