"""A model whose fit waits at a gate (a file): lets a fault test catch a sweep job while it runs.

A sweep of fast jobs can finish between two polls of the store, so a test that must signal or kill a
*running* job cannot rely on the job being slow. :class:`GatedMean` is the null model of
:mod:`copacc.zoo.end_to_end` with one difference: ``fit`` blocks until the file ``gate`` exists
(the test creates it when it wants the jobs to go on), and fails after ``timeout_s`` so that a broken
test cannot hang CI. The sweep subprocesses import it as ``tests.gate.GatedMean`` (the repository root
on ``PYTHONPATH``), through the Hydra override ``model._target_=tests.gate.GatedMean``.

Examples
--------
>>> import numpy as np, tempfile
>>> with tempfile.NamedTemporaryFile() as gate:                 # the gate is open: it exists
...     GatedMean(gate=gate.name).fit(np.zeros((2, 1)), np.array([[0.0], [2.0]])).predict(np.zeros((1, 1)))
array([[1.]])
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from copacc.zoo.end_to_end import MeanProfile


class GatedMean(MeanProfile):
    """:class:`~copacc.zoo.end_to_end.MeanProfile` whose ``fit`` waits until the file ``gate`` exists.

    Parameters
    ----------
    gate : str
        Path of the gate file; ``fit`` polls for it every 0.1 s.
    timeout_s : float
        How long ``fit`` waits before it raises :class:`TimeoutError` (s).
    """

    def __init__(self, gate: str = "", timeout_s: float = 600.0) -> None:
        self.gate = gate
        self.timeout_s = timeout_s

    def _fit(self, X: np.ndarray, A: np.ndarray) -> GatedMean:
        if not self.gate:
            raise ValueError("GatedMean.gate is empty: expected the path of the gate file")
        t0 = time.monotonic()
        while not Path(self.gate).exists():
            if time.monotonic() - t0 > self.timeout_s:
                raise TimeoutError(f"gate {self.gate} not opened within {self.timeout_s} s")
            time.sleep(0.1)
        return super()._fit(X, A)
