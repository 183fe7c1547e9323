"""The compiled step loop (:mod:`copacc.data.twin.kernel`) against the NumPy loop it replaces.

The NumPy loop of :func:`copacc.data.twin.simulate.simulate_batch` stays the reference (and the path of
runs with an ACC reference policy). On a batch of every trip type and of several drivers, the kernel
must give the same discrete results (completion, intents, overrides, the number of recorded steps) and
every recorded sample and per-episode output within the data tolerance of the determinism contract; on
this machine they are bit-identical, and so are the data sets (the same fingerprint).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import copacc.data.twin.simulate as sim
from copacc.data.twin.config import LoggerConfig, TripConfig, TwinConfig
from copacc.data.twin.dataset import simulate_dataset
from copacc.data.twin.driver import DriverParams, sample_fleet
from copacc.data.twin.scenario import TRIP_CODES, sample_encounters
from copacc.reproducibility import DATA_ATOL, DATA_RTOL

DISCRETE = ("complete", "intent", "overridden", "would_override", "n_steps", "reference_status")
FLOATS = ("t0_s", "t_end_s", "t_signal_s", "t_signal_return_s", "lane_change_s", "urgency", "context_urgency",
          "amplitude_mps2", "peak_time_s", "override_start_s", "override_end_s", "blocked_s", "speed_t0_mps",
          "gap_t0_m")


def _short(cfg: TwinConfig) -> TwinConfig:
    """No long car-following stretch before the pass: shorter episodes, so the NumPy loop runs a few seconds."""
    return dataclasses.replace(cfg, driver=dataclasses.replace(cfg.driver, follow_share=0.0))


@pytest.fixture(scope="module", params=[6, pytest.param(48, marks=pytest.mark.slow)], ids=["6", "48"])
def both(request):
    """One batch (3 drivers x the three trip types: 6 encounters in the fast tier, 48 in the slow one) through
    the kernel and the NumPy loop."""
    cfg = _short(TwinConfig(n_drivers=3))
    fleet = sample_fleet(cfg, np.random.default_rng([0, 99991]))
    types = ["forced_acc", "manual", "shared"] * (request.param // 3)
    codes = np.array([TRIP_CODES[t] for t in types])
    owner = np.arange(len(codes)) % 3
    encs = [sample_encounters(codes[owner == j], cfg, fleet[j], np.random.default_rng([0, j])) for j in range(3)]
    from copacc.data.twin.scenario import concat_encounters
    enc = concat_encounters(encs)
    params = DriverParams.stack(fleet, np.repeat(np.arange(3), [e.n for e in encs]))
    seeds = np.arange(enc.n, dtype=np.uint64) + 1000
    fast = sim.simulate_batch(enc, cfg, params, seeds)
    try:
        sim.USE_KERNEL = False
        ref = sim.simulate_batch(enc, cfg, params, seeds)
    finally:
        sim.USE_KERNEL = True
    return fast, ref


def test_the_kernel_gives_the_numpy_loop_s_discrete_results(both) -> None:
    fast, ref = both
    assert fast.complete.sum() >= 0.8 * len(fast.complete)          # the batch exercises finished overtakes
    if len(fast.complete) >= 48:
        assert fast.overridden.any() and (~fast.overridden).any() and set(np.unique(fast.intent)) >= {0, 1}
    for f in DISCRETE:
        np.testing.assert_array_equal(getattr(fast, f), getattr(ref, f), err_msg=f)
    assert fast.rec["speed"].shape == ref.rec["speed"].shape      # the same number of batch steps


def test_the_kernel_s_outputs_and_every_recorded_sample_are_within_the_contract(both) -> None:
    fast, ref = both
    for f in FLOATS:
        np.testing.assert_allclose(getattr(fast, f), getattr(ref, f), rtol=DATA_RTOL, atol=DATA_ATOL, err_msg=f)
    for col in range(len(fast.n_steps)):
        a, b = fast.episode_state(col), ref.episode_state(col)
        for ch in a:
            np.testing.assert_allclose(a[ch], b[ch], rtol=DATA_RTOL, atol=DATA_ATOL, err_msg=f"{ch}, episode {col}")


@pytest.mark.slow   # the NumPy loop over two trips
def test_a_data_set_simulated_by_either_loop_is_the_same(tmp_path: Path) -> None:
    """Same events, modes and truth profiles; on one machine the same bytes (the fingerprint)."""
    cfg = _short(TwinConfig(trips={"a": TripConfig("shared", 6), "b": TripConfig("manual", 4)},
                            logger=LoggerConfig(formats=["parquet"])))
    fast = simulate_dataset(cfg, 3, tmp_path / "fast", progress=False)
    try:
        sim.USE_KERNEL = False
        ref = simulate_dataset(cfg, 3, tmp_path / "ref", progress=False)
    finally:
        sim.USE_KERNEL = True
    assert list(fast.events["mode"]) == list(ref.events["mode"]) and list(fast.events["intent"]) == list(ref.events["intent"])
    np.testing.assert_allclose(np.stack(fast.events["desired_profile"]), np.stack(ref.events["desired_profile"]),
                               rtol=DATA_RTOL, atol=DATA_ATOL)
    assert fast.fingerprint == ref.fingerprint
