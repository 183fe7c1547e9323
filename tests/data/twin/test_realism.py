"""The realism report: known answers for its processing, and the default twin inside the issue's bands."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from copacc.data.twin.dataset import TwinDataset
from copacc.data.twin.realism import following_samples, measure_dataset, moving_average, realism_table
from tests.conftest import ROOT

#: The promise of issue 18: the default twin stays inside these (measured as the references were).
BANDS = {
    "acc_headway_p50_s": (1.5, 2.5),
    "acc_accel_p99_mps2": (0.8, 1.6),
    "acc_abs_jerk_p99_mps3": (-np.inf, 2.5),
    "human_headway_p50_s": (1.2, 2.0),
}


def _frame(t: np.ndarray, v: np.ndarray, dist: np.ndarray, state: float) -> dict[str, np.ndarray]:
    n = len(t)
    return {"speed": v, "target_distance": dist, "target_valid": np.ones(n), "lane_id": np.zeros(n),
            "turn_signal": np.zeros(n), "acc_state": np.full(n, state)}


def test_processing_known_answers() -> None:
    # constant 25 m/s at a 50 m gap: headway 2 s exactly, no acceleration
    t = np.arange(0, 60, 0.1)
    fs = following_samples(t, _frame(t, np.full_like(t, 25.0), np.full_like(t, 50.0), 3.0), "shared")
    assert len(fs["human"]["headway_s"]) == 0 and len(fs["acc"]["headway_s"]) > 500
    np.testing.assert_allclose(fs["acc"]["headway_s"], 2.0)
    assert np.abs(fs["acc"]["accel_mps2"]).max() < 1e-9
    # a speed sine of amplitude 2 m/s and period 20 s: acceleration amplitude 2*2*pi/20 (1 s average: x 0.984)
    v = 25.0 + 2.0 * np.sin(2 * np.pi * t / 20.0)
    fs = following_samples(t, _frame(t, v, 2.0 * v, 0.0), "manual")
    amp = 2.0 * 2 * np.pi / 20.0 * np.sinc(1.0 / 20.0)
    assert np.abs(fs["human"]["accel_mps2"][20:-20]).max() == pytest.approx(amp, rel=0.02)
    # below 15 m/s, out of the ego lane or beyond 6 s of headway: not following
    for change in ({"speed": np.full_like(t, 14.0)}, {"lane_id": np.ones_like(t)},
                   {"target_distance": np.full_like(t, 200.0)}):
        fr = {**_frame(t, np.full_like(t, 25.0), np.full_like(t, 50.0), 3.0), **change}
        assert len(following_samples(t, fr, "shared")["acc"]["headway_s"]) == 0
    np.testing.assert_allclose(moving_average(np.array([1.0, np.nan, 3.0]), 3), [1.0, 2.0, 3.0])


def test_table_verdicts_and_reference_config() -> None:
    refs = yaml.safe_load((ROOT / "conf" / "realism" / "default.yaml").read_text())
    for key, (lo, hi) in BANDS.items():           # the report's config carries the bands
        band = refs[key]["band"]
        assert (band[0] if band[0] is not None else -np.inf, band[1]) == (lo, hi), key
        assert refs[key]["source"]
    tab = realism_table({"acc_headway_p50_s": 3.1, "acc_accel_p99_mps2": 1.0}, refs).set_index("quantity")
    assert tab.loc["ACC following time headway p50", "verdict"] == "OUT OF BAND"
    assert tab.loc["ACC acceleration p99 while following", "verdict"] == "in band"


@pytest.fixture(scope="module")
def measured(default_ds: TwinDataset) -> dict[str, float]:
    return measure_dataset(default_ds.root)


@pytest.mark.slow   # the bands hold for the default twin
@pytest.mark.parametrize("key", sorted(BANDS))
def test_default_twin_is_inside_the_realism_bands(measured: dict[str, float], key: str) -> None:
    lo, hi = BANDS[key]
    assert lo <= measured[key] <= hi, f"{key} = {measured[key]:.3f}, band [{lo}, {hi}]"


@pytest.mark.slow   # the default twin's figures
def test_default_twin_covers_the_reference_speeds_and_human_timing(measured: dict[str, float]) -> None:
    assert measured["acc_following_s"] > 1800 and measured["human_following_s"] > 1800   # long following
    assert measured["speed_p1_mps"] < 17.0 and measured["speed_p99_mps"] > 34.0          # 15-36 m/s
    assert 5.0 <= measured["lane_change_mean_s"] <= 7.5 and 1.2 <= measured["lane_change_sd_s"] <= 2.8
    assert measured["throttle_onset_rate_p50_pct_s"] < 100.0      # no step: the pedal is rate limited
    assert measured["release_at_t_end_share"] < 0.2               # releases are not tied to t_end
