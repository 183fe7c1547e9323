"""The determinism contract across CPUs, checked on one machine (``docs/install.md``, "Reproducibility").

The same small pipeline (:mod:`tests.contract_snapshot`: twin, EventSet, the paper protocol with a hybrid,
the MLP and the paper's CNN decoder) runs twice in fresh processes: as this CPU computes, and as an older CPU would —
NumPy on its baseline kernels (``NPY_DISABLE_CPU_FEATURES`` = the SIMD targets it dispatches to here),
OpenBLAS on an older core's, PyTorch on its unvectorised kernels. The two must give the same events, modes, skipped events, K and labels,
data floats within :data:`~copacc.reproducibility.DATA_RTOL`, metrics within
:data:`~copacc.reproducibility.METRIC_RTOL`; the logged channels (quantised to their sensor resolution)
byte-identical. Where the other kernels change a file (the float32 noise-free state) the test says
which, and that is the contract: bytes are the same on one machine only.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from copacc.reproducibility import (
    DATA_ATOL,
    DATA_RTOL,
    METRIC_ATOL,
    METRIC_RTOL,
    baseline_environment,
    compare_records,
)
from tests.conftest import ROOT


def _snapshot(out: Path, extra_env: dict[str, str]) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in baseline_environment()}
    env.update(extra_env)
    r = subprocess.run([sys.executable, "-m", "tests.contract_snapshot", str(out)], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads((out / "snapshot.json").read_text())


@pytest.fixture(scope="module")
def snapshots(tmp_path_factory) -> tuple[dict, dict, dict[str, str]]:
    env = baseline_environment()
    here = _snapshot(tmp_path_factory.mktemp("this-cpu"), {})
    other = _snapshot(tmp_path_factory.mktemp("baseline-cpu"), env)
    return here, other, env


def test_the_baseline_environment_disables_what_numpy_dispatches_here() -> None:
    """The child really computes otherwise: with the environment, NumPy dispatches to no SIMD target above
    its baseline (on a CPU with none above the baseline there is nothing to disable, and this says so)."""
    env = {**os.environ, **baseline_environment()}
    code = "from copacc.reproducibility import dispatched_targets; print(','.join(dispatched_targets()))"
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "", r.stdout + r.stderr


@pytest.mark.slow   # two processes simulate, build and fit
def test_another_cpu_gets_the_same_events_labels_and_numbers_within_tolerance(snapshots) -> None:
    here, other, env = snapshots
    exact = {k: here[k] for k in ("events", "skipped")}
    assert compare_records(exact, {k: other[k] for k in exact}, rtol=0.0, atol=0.0) == []
    truth_discrete = {k: here["truth"][k] for k in ("intent", "mode")}
    assert compare_records(truth_discrete, {k: other["truth"][k] for k in truth_discrete}, 0.0, 0.0) == []
    data = {"truth": here["truth"], "contexts": here["contexts"], "profiles": here["profiles"]}
    diffs = compare_records(data, {k: other[k] for k in data}, rtol=DATA_RTOL, atol=DATA_ATOL)
    assert not diffs, f"data beyond the contract under {env}: {diffs[:5]}"
    for model in ("hybrid", "mlp", "cnn"):
        a, b = here[model], other[model]
        labels = {k: v for k, v in a.items() if k != "metrics"}
        assert compare_records(labels, {k: b[k] for k in labels}, 0.0, 0.0) == [], model
        k = [m for m in a["metrics"] if m.endswith("/k")]
        assert all(a["metrics"][m] == b["metrics"][m] for m in k)
        diffs = compare_records(a["metrics"], b["metrics"], rtol=METRIC_RTOL, atol=METRIC_ATOL)
        assert not diffs, f"{model}: metrics beyond the contract under {env}: {diffs[:5]}"


@pytest.mark.slow   # two processes simulate, build and fit
def test_the_logged_channels_are_byte_identical_and_only_the_noise_free_state_may_differ(snapshots) -> None:
    """The logs are quantised to their sensor resolution, as a car's logger writes them: the same bytes on
    the other kernels. The float32 noise-free state (a test oracle, not a log) may differ in its last bits."""
    here, other, _ = snapshots
    differ = sorted(f for f in here["files"] if here["files"][f] != other["files"].get(f))
    assert set(here["files"]) == set(other["files"])
    assert all(f.startswith("truth/") and f.endswith("_state.parquet") for f in differ), differ
    assert any(f.startswith("logs/") for f in here["files"])
