"""Twin logs -> EventSet reproduces the twin's ground truth, checked against an independent oracle.

The reference of every comparison is :mod:`tests.data.truth_oracle`: the twin's noise-free 100 Hz state
evaluated at the annotated instants by code that shares nothing with the builder. Beyond per-event
tolerances, the time offset between the built signals and the truth is measured (a least-squares fit of
``built(t) = truth(t + s)``): a window or a context taken one sample (20 ms) off moves it far outside its
bound, which noise alone never does (each mutant was tried: see docs/testing.md). The fast tier runs on
the small twin; the slow tier repeats the comparisons on the default twin.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from copacc.data.eventset import EventSet
from copacc.data.features import FEATURE_NAMES
from tests.data import truth_oracle as oracle

#: Stated tolerances: |feature from the noisy logs - the oracle's feature from the noise-free state|, per
#: event (measured maxima, small twin / default twin, seed 0, in brackets)
TOLERANCE = {
    "ego_speed": 0.1,           # m/s    (0.053 / 0.053)
    "rel_speed": 0.3,           # m/s    (0.17 / 0.23)
    "distance": 0.6,            # m      (0.29 / 0.43)
    "speed_deficit": 0.1,       # m/s    (0.053 / 0.053)
    "time_headway": 0.025,      # s      (0.016 / 0.016)
    "inverse_ttc": 0.025,       # 1/s    (0.016 / 0.0065; the radar holds its last track: a short gap at t0 moves fast)
    "std_steering": 0.25,       # deg    (0.16 / 0.18; the 0.2 deg sensor noise dominates this feature)
    "std_long_jerk": 0.06,      # m/s^3  (0.029 / 0.039)
    "std_throttle": 0.1,        # %      (0.063 / 0.057)
    "max_abs_lat_jerk": 0.45,   # m/s^3  (0.19 / 0.32; the maximum of a differentiated noisy signal)
    "mean_target_accel": 0.08,  # m/s^2  (0.032 / 0.042)
}
#: bounds of the measured time offsets (ms): the builder takes every quantity at its instant; the radar's
#: channels are sample-and-hold at 20 Hz (measured: profile +2.3 / +0.6, speed -0.9 / +0.4, distance
#: -11.5 / -10.9 ms, small / default twin). One sample (20 ms) late or early is outside.
SHIFT_MS = {"profile": (-8.0, 8.0), "speed": (-8.0, 8.0), "window": (-8.0, 8.0), "distance": (-25.0, 8.0)}


@pytest.fixture(params=["small", pytest.param("default", marks=pytest.mark.slow)])
def twin(request):
    """(data set, EventSet, build report) of the small twin (fast tier) and of the default twin (slow)."""
    ds = request.getfixturevalue(f"{request.param}_ds")
    es, report = request.getfixturevalue(f"{request.param}_es")
    return ds, es, report


def test_every_annotated_event_is_kept_with_its_window(twin) -> None:
    ds, es, report = twin
    assert es.n == len(ds.annotations) and report.skipped.empty
    ann = ds.annotations.set_index(["trip", "event"])
    key = pd.MultiIndex.from_arrays([es.trip, es.event])
    np.testing.assert_array_equal(es.t0, ann.loc[key, "t0"].to_numpy())
    np.testing.assert_array_equal(es.t_end, ann.loc[key, "t_end"].to_numpy())
    np.testing.assert_allclose(es.durations_s, es.t_end - es.t0)
    # the context window ends at t0 and starts 5 s before: 251 samples at 50 Hz
    assert es.windows.shape == (es.n, len(es.window_channels), 251)


def _window_times(es: EventSet) -> np.ndarray:
    return np.linspace(es.t0 - 5.0, es.t0, es.windows.shape[2], axis=1)          # (N, 251) s


def _window_rms(ds, es: EventSet, channel: str, shift_s: float, demean: bool = False) -> float:
    """Median over events of the RMS difference between the context window of ``channel`` and the
    noise-free 100 Hz state at the window's times shifted by ``shift_s``."""
    j = es.window_channels.index(channel)
    col = "accel_imu" if channel == "accel_long" else channel
    ref = oracle.truth_at(ds.root, es.trip, _window_times(es) + shift_s, col)
    w = es.windows[:, j].astype(float)
    if demean:                   # the IMU's per-trip bias is not an alignment error
        w, ref = w - w.mean(axis=1, keepdims=True), ref - ref.mean(axis=1, keepdims=True)
    return float(np.median(np.sqrt(np.mean((w - ref) ** 2, axis=1))))


def test_context_window_is_the_signal_over_the_5_s_before_t0(twin) -> None:
    """Every sample of the window, against the noise-free state at the same instants: the residual is
    sensor noise only (measured: speed 0.016 m/s, acceleration 0.031 m/s²) and the window's time offset
    to the truth a fraction of a sample; a window misplaced by 1 s makes the residual 5-9 times larger."""
    ds, es, _ = twin
    assert _window_rms(ds, es, "speed", 0.0) < 0.025
    assert _window_rms(ds, es, "accel_long", 0.0, demean=True) < 0.04
    assert _window_rms(ds, es, "speed", 1.0) > 0.1 and _window_rms(ds, es, "speed", -1.0) > 0.1
    tw = _window_times(es)
    ref = oracle.truth_at(ds.root, es.trip, tw, "speed")
    rate = oracle.truth_at(ds.root, es.trip, tw, "accel_long")
    w = es.windows[:, es.window_channels.index("speed")]
    s = 1e3 * oracle.time_shift_s(w, ref, rate, per_row_offset=False)
    lo, hi = SHIFT_MS["window"]
    assert lo < s < hi, f"the speed window is {s:+.1f} ms off the truth"


def test_mode_of_every_event_matches_the_ground_truth(twin) -> None:
    ds, es, _ = twin
    truth = ds.events.set_index(["trip", "event"])["mode"]
    key = pd.MultiIndex.from_arrays([es.trip, es.event])
    assert (truth.loc[key].to_numpy() == es.mode).all()


def test_features_from_noisy_logs_match_the_noise_free_state(twin) -> None:
    """Each of the 11 features within its tolerance of the oracle's, and the kinematic ones taken at t0:
    their time offset to the truth (ego speed against the acceleration, distance against the relative
    speed) within a fraction of a sample."""
    ds, es, _ = twin
    X0 = oracle.truth_contexts(ds.root, es.trip, es.t0)
    assert list(oracle.FEATURES) == list(FEATURE_NAMES) and X0.shape == es.contexts.shape
    diff = np.abs(es.contexts - X0)
    for j, f in enumerate(FEATURE_NAMES):
        assert diff[:, j].max() <= TOLERANCE[f], f"{f}: max deviation {diff[:, j].max():.4f}"
    acc0 = oracle.truth_at(ds.root, es.trip, es.t0[:, None], "accel_long")[:, 0]
    for name, j, rate in (("speed", 0, acc0), ("distance", 2, X0[:, 1])):
        s = 1e3 * oracle.time_shift_s(es.contexts[:, j], X0[:, j], rate, per_row_offset=False)
        lo, hi = SHIFT_MS[name]
        assert lo < s < hi, f"{FEATURE_NAMES[j]} is taken {s:+.1f} ms off t0"


def test_profiles_are_the_acceleration_over_the_annotated_window(twin) -> None:
    """The profile against the IMU's noise-free acceleration at the same L instants of [t0, t_end]: sensor
    noise and the IMU's bias only, and no time offset (the action window one sample late is +20 ms)."""
    ds, es, _ = twin
    P0 = oracle.truth_profiles(ds.root, es.trip, es.t0, es.t_end, es.L)
    rmse = np.sqrt(((es.profiles - P0) ** 2).mean(axis=1))
    assert rmse.max() < 0.06     # m/s^2: sensor noise 0.04, quantisation 0.01, IMU bias (measured 0.040 / 0.043)
    tt = es.t0[:, None] + np.linspace(0.0, 1.0, es.L)[None] * (es.t_end - es.t0)[:, None]
    rate = (oracle.truth_at(ds.root, es.trip, tt + 0.005, "accel_imu")
            - oracle.truth_at(ds.root, es.trip, tt - 0.005, "accel_imu")) / 0.01
    s = 1e3 * oracle.time_shift_s(es.profiles, P0, rate)
    lo, hi = SHIFT_MS["profile"]
    assert lo < s < hi, f"the action window is {s:+.1f} ms off [t0, t_end]"


def test_profiles_carry_the_driver_s_acceleration(twin) -> None:
    ds, es, _ = twin
    d = es.descriptors()
    truth = ds.events.set_index(["trip", "event"])
    key = pd.MultiIndex.from_arrays([es.trip, es.event])
    peak_true = truth.loc[key, "peak_accel_mps2"].to_numpy()
    assert np.corrcoef(d["peak_accel"], peak_true)[0, 1] > 0.98
    # velocity gained over the action window matches the speed change in the truth
    assert (d["velocity_gained"][es.mode == "override"] > 0).all()


def test_eventset_round_trip_and_fingerprint(small_es, tmp_path: Path) -> None:
    es, _ = small_es
    es.save(tmp_path)
    back = EventSet.load(tmp_path)
    assert back.fingerprint == es.fingerprint
    np.testing.assert_array_equal(back.contexts, es.contexts)
    np.testing.assert_array_equal(back.profiles, es.profiles)
    np.testing.assert_array_equal(back.windows, es.windows)
    assert list(back.mode) == list(es.mode)
    changed = es.subset(np.arange(es.n))
    changed.contexts[0, 0] += 1e-9
    assert changed.fingerprint != es.fingerprint


@pytest.mark.slow   # the medians by mode are the default twin's
def test_summary_and_context_figure(default_es, tmp_path: Path) -> None:
    from copacc.plots import plot_context_analysis

    es, _ = default_es
    s = es.summary()
    assert s["counts_by_mode"]["events"].sum() == 223
    med = s["features_by_mode"]
    assert med.loc["speed_deficit", "override"] > med.loc["speed_deficit", "accepted_acc"]
    assert med.loc["ego_speed", "override"] < med.loc["ego_speed", "accepted_acc"]
    assert med.loc["distance", "override"] < med.loc["distance", "accepted_acc"]
    p = plot_context_analysis(es.contexts_frame(), es.mode, tmp_path / "ctx.png")
    assert p.stat().st_size > 10_000


def test_mdf4_logs_give_the_same_eventset_as_parquet(small_ds, small_es, tmp_path: Path) -> None:
    from copacc.data.build import build_eventset
    from copacc.data.ingest.readers_table import identity_map

    es, _ = small_es
    logs = tmp_path / "logs"
    logs.mkdir()
    trip = small_ds.trips["trip"].iloc[2]
    (logs / f"{trip}.mf4").symlink_to(small_ds.root / "logs" / f"{trip}.mf4")
    ann = small_ds.annotations[small_ds.annotations["trip"] == trip]
    mdf_es, rep = build_eventset(logs, ann, identity_map(), trips=small_ds.root / "trips.csv", progress=False)
    sel = es.trip == trip
    assert rep.skipped.empty and mdf_es.n == sel.sum()
    np.testing.assert_allclose(mdf_es.contexts, es.contexts[sel], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(mdf_es.profiles, es.profiles[sel], rtol=1e-6, atol=1e-6)
    assert list(mdf_es.mode) == list(es.mode[sel])
