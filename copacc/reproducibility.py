"""The determinism contract: what stays identical on one machine, and what across CPUs, within which tolerance.

NumPy picks its SIMD kernels (``exp``, ``log``, ``sin``, …) by CPU at import, OpenBLAS its BLAS
kernels, PyTorch its convolution kernels: the same code on another CPU computes the last bits of a
float differently. copacc therefore promises two things (``docs/install.md``, "Reproducibility"):

* **One machine** (same lock, config and seed): identical bytes — data files, fingerprints, metrics.
* **Across CPUs**: the same *discrete* results — events (trip, id, annotated t0 / t_end), modes,
  skipped events and their reasons, counts, K, cluster and predicted labels, band verdicts — and every
  float within a stated tolerance: :data:`DATA_RTOL` / :data:`DATA_ATOL` for what the twin and the
  EventSet build compute (the logged channels are quantised to their sensor resolution, as a real
  logger writes them, so they are byte-identical in practice; a value within float error of a
  quantisation boundary may move by one step), :data:`METRIC_RTOL` for what a fitted model scores.
  A fingerprint (a hash of bytes) identifies a data set *on one machine*; no check compares one
  across machines.

:func:`compare_records` checks two JSON-like records against that contract (ints, strings and bools
exactly, floats within tolerance) and says where they differ; :func:`dispatched_targets` and
:func:`baseline_environment` let one machine play another CPU: with the environment it returns,
NumPy runs its baseline kernels, OpenBLAS an older core's and PyTorch its unvectorised ones
(``tests/test_reproducibility.py``).

Examples
--------
>>> compare_records({"k": 3, "mse": 0.27631}, {"k": 3, "mse": 0.27629}, rtol=METRIC_RTOL)
[]
>>> compare_records({"k": 3, "labels": [0, 1]}, {"k": 4, "labels": [0, 2]})
['k: 3 != 4', 'labels[1]: 1 != 2']
>>> compare_records({"x": 1.0}, {"x": 1.1}, rtol=0.01)
['x: 1.0 vs 1.1 (|diff| 0.1 > 0.011)']
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["DATA_RTOL", "DATA_ATOL", "METRIC_RTOL", "METRIC_ATOL", "compare_records", "dispatched_targets",
           "baseline_environment", "OPENBLAS_BASELINE_CORE"]

#: relative tolerance of data floats across CPUs (twin truth, EventSet contexts and profiles, feature
#: medians, realism figures). The measured deviation is stated in docs/install.md.
DATA_RTOL = 1e-5
#: absolute tolerance of data floats across CPUs, in the value's SI unit (for values near zero; the
#: float32 noise-free state carries ~1e-7 of a float32 ``sin``'s last bits).
DATA_ATOL = 1e-6
#: relative tolerance of metrics of fitted models across CPUs (BLAS and PyTorch kernels differ in
#: their last bits, and an iterative fit carries the difference along).
METRIC_RTOL = 1e-2
#: absolute tolerance of metrics near zero.
METRIC_ATOL = 1e-4
#: the OpenBLAS core whose kernels :func:`baseline_environment` asks for (AVX, no AVX2 / FMA)
OPENBLAS_BASELINE_CORE = "Sandybridge"


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def compare_records(a: Any, b: Any, rtol: float = DATA_RTOL, atol: float = DATA_ATOL, path: str = "") -> list[str]:
    """Where two records differ under the contract: ``[]`` when they agree.

    Mappings must have the same keys, sequences the same length; ints, bools, strings and None must
    be equal; a float (on either side) must be within ``atol + rtol * max(|a|, |b|)`` of the other,
    NaN equal only to NaN.

    Parameters
    ----------
    a, b : JSON-like (dict, list, tuple, int, float, str, bool, None)
    rtol, atol : float
        The float tolerance.
    path : str
        Prefix of the locations in the messages.

    Returns
    -------
    list of str
        One message per difference, each naming its location (``key.sub[3]``).
    """
    here = path or "<record>"
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        out = []
        if set(a) != set(b):
            out.append(f"{here}: keys differ (only in the first: {sorted(set(a) - set(b))}, only in the "
                       f"second: {sorted(set(b) - set(a))})")
        for k in a:
            if k in b:
                out += compare_records(a[k], b[k], rtol, atol, f"{path}.{k}" if path else str(k))
        return out
    if isinstance(a, Sequence) and isinstance(b, Sequence) and not isinstance(a, str) and not isinstance(b, str):
        if len(a) != len(b):
            return [f"{here}: lengths differ ({len(a)} != {len(b)})"]
        return [m for i, (x, y) in enumerate(zip(a, b)) for m in compare_records(x, y, rtol, atol, f"{path}[{i}]")]
    if _is_number(a) and _is_number(b) and (isinstance(a, float) or isinstance(b, float)):
        x, y = float(a), float(b)
        if math.isnan(x) or math.isnan(y):
            return [] if math.isnan(x) and math.isnan(y) else [f"{here}: {a!r} vs {b!r}"]
        if math.isinf(x) or math.isinf(y):
            return [] if x == y else [f"{here}: {a!r} vs {b!r}"]
        tol = atol + rtol * max(abs(x), abs(y))
        return [] if abs(x - y) <= tol else [f"{here}: {a!r} vs {b!r} (|diff| {abs(x - y):.3g} > {tol:.3g})"]
    if type(a) is not type(b) and not (_is_number(a) and _is_number(b)):
        return [f"{here}: {a!r} ({type(a).__name__}) != {b!r} ({type(b).__name__})"]
    return [] if a == b else [f"{here}: {a!r} != {b!r}"]


def dispatched_targets() -> list[str]:
    """The SIMD targets above the build's baseline that NumPy dispatches to on this CPU (e.g. ``['X86_V3']``),
    read from :func:`numpy.lib.introspect.opt_func_info`.

    Examples
    --------
    >>> all(not t.startswith("baseline") for t in dispatched_targets())
    True
    """
    from numpy.lib.introspect import opt_func_info
    cur = {v["current"] for sig in opt_func_info().values() for v in sig.values()}
    return sorted(t for t in cur if t and not t.startswith("baseline") and t.lower() != "none")


def baseline_environment() -> dict[str, str]:
    """Environment variables under which a child process computes as an older CPU would: NumPy's baseline
    kernels (``NPY_DISABLE_CPU_FEATURES`` = the dispatched targets), OpenBLAS's kernels for
    :data:`OPENBLAS_BASELINE_CORE` (``OPENBLAS_CORETYPE``) and PyTorch's non-vectorised ATen kernels and
    SSE4.1 oneDNN convolutions (``ATEN_CPU_CAPABILITY=default``, ``ONEDNN_MAX_CPU_ISA=SSE41``)."""
    env = {"OPENBLAS_CORETYPE": OPENBLAS_BASELINE_CORE, "ATEN_CPU_CAPABILITY": "default", "ONEDNN_MAX_CPU_ISA": "SSE41"}
    targets = dispatched_targets()
    if targets:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(targets)
    return env
