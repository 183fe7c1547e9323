"""The context features on known answers at their bounds: the target speed's rule, the divisions' guards,
the jerk filter against SciPy's Savitzky–Golay filter (short grids, short stretches, a frame without
margins), and the target acceleration's fallback on finite runs.

Written for mutants of ``copacc/data/features.py`` that the data-path tests let survive (``make mutants``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import savgol_filter

from copacc.data.features import _derivative_of_runs, context_features, derivative

DT = 0.02
T = np.arange(0.0, 12.0 + DT / 2, DT)


def _frame(**over) -> dict[str, np.ndarray]:
    n = len(T)
    f = {"speed": np.full(n, 30.0), "target_rel_speed": np.full(n, -2.0), "target_distance": np.full(n, 60.0),
         "acc_state": np.full(n, 3.0), "acc_set_speed": np.full(n, 35.0), "speed_limit": np.full(n, 36.0),
         "steering_angle": np.zeros(n), "accel_long": np.sin(T), "accel_lat": np.cos(1.3 * T),
         "throttle": np.zeros(n), "target_accel": np.full(n, 0.1)}
    f.update({k: (np.full(n, v) if np.isscalar(v) else v) for k, v in over.items()})
    return f


def test_the_target_speed_is_the_set_speed_only_when_the_acc_is_engaged_with_one() -> None:
    for state, vset, target in ((2, 35.0, 35.0), (3, 35.0, 35.0), (4, 35.0, 35.0), (1, 35.0, 36.0),
                                (0, 35.0, 36.0), (3, 0.0, 36.0), (3, 0.5, 0.5)):
        f = context_features(T, _frame(acc_state=float(state), acc_set_speed=vset), t0=8.0)
        assert f["speed_deficit"] == pytest.approx(target - 30.0), (state, vset)
    # the state at t0 decides, not the first sample's
    state = np.where(T < 1.0, 0.0, 3.0)
    assert context_features(T, _frame(acc_state=state), t0=8.0)["speed_deficit"] == pytest.approx(5.0)
    state = np.where(T < 1.0, 3.0, 0.0)
    assert context_features(T, _frame(acc_state=state), t0=8.0)["speed_deficit"] == pytest.approx(6.0)


def test_headway_and_inverse_ttc_are_nan_only_where_they_divide_by_zero() -> None:
    assert context_features(T, _frame(speed=0.5), t0=8.0)["time_headway"] == pytest.approx(120.0)
    assert np.isnan(context_features(T, _frame(speed=0.0), t0=8.0)["time_headway"])
    assert context_features(T, _frame(target_distance=0.5), t0=8.0)["inverse_ttc"] == pytest.approx(4.0)
    assert np.isnan(context_features(T, _frame(target_distance=0.0), t0=8.0)["inverse_ttc"])


def test_the_derivative_is_scipys_savitzky_golay_filter() -> None:
    x = np.sin(1.7 * T) + 0.3 * T ** 3 / 100
    np.testing.assert_allclose(derivative(x, DT), savgol_filter(x, 25, 2, deriv=1, delta=DT, mode="interp"))
    coarse = x[::10]                                          # 5 Hz: round(0.5 / 0.2) | 1 = 3, at least 5 samples
    np.testing.assert_allclose(derivative(coarse, 0.2), savgol_filter(coarse, 5, 2, deriv=1, delta=0.2, mode="interp"))
    exact = x[:25]                                            # as long as the filter: the filter, not a gradient
    np.testing.assert_allclose(derivative(exact, DT), savgol_filter(exact, 25, 2, deriv=1, delta=DT, mode="interp"))
    np.testing.assert_allclose(derivative(x[:24], DT), np.gradient(x[:24], DT))
    inner = derivative(x, DT, edges=False)[12:-12]            # without the edge fits: the same inner values
    np.testing.assert_array_equal(inner, derivative(x, DT)[12:-12])


def test_jerks_of_a_frame_without_margins_are_fitted_at_the_edges() -> None:
    """A frame that starts at t0 - 5 s (no 0.5 s margin before the window): the jerks at its first samples
    come from the filter's edge fit on the stretch there is."""
    sel = T >= 3.0 - 1e-9
    t, fr = T[sel], {k: v[sel] for k, v in _frame().items()}
    f = context_features(t, fr, t0=8.0)
    ext = (t >= 8.0 - 5.5 - 1e-9) & (t <= 8.5 + 1e-9)
    win = (t >= 3.0 - 1e-9) & (t <= 8.0 + 1e-9)
    jerk = savgol_filter(fr["accel_long"][ext], 25, 2, deriv=1, delta=DT, mode="interp")[win[ext]]
    lat = savgol_filter(fr["accel_lat"][ext], 25, 2, deriv=1, delta=DT, mode="interp")[win[ext]]
    assert f["std_long_jerk"] == pytest.approx(np.std(jerk), rel=1e-12)
    assert f["max_abs_lat_jerk"] == pytest.approx(np.max(np.abs(lat)), rel=1e-12)


@pytest.mark.parametrize("side", ["before", "after"])
def test_jerks_are_the_filter_s_on_the_stretch_for_every_margin_length(side: str) -> None:
    """Margins of 0 to 30 samples (the filter's half window is 12) before the window or after t0: the
    jerk features equal SciPy's filter with its edge fit on the stretch the frame holds."""
    t0 = 8.0
    for m in range(31):
        lo, hi = (t0 - 5.0 - m * DT, t0 + 0.5) if side == "before" else (t0 - 6.0, t0 + m * DT)
        sel = (T >= lo - 1e-9) & (T <= hi + 1e-9)
        t, fr = T[sel], {k: v[sel] for k, v in _frame().items()}
        f = context_features(t, fr, t0=t0)
        ext = (t >= t0 - 5.5 - 1e-9) & (t <= t0 + 0.5 + 1e-9)
        win = (t >= t0 - 5.0 - 1e-9) & (t <= t0 + 1e-9)
        jerk = savgol_filter(fr["accel_long"][ext], 25, 2, deriv=1, delta=DT, mode="interp")[win[ext]]
        assert f["std_long_jerk"] == pytest.approx(np.std(jerk), rel=1e-9), (side, m)


def test_the_target_acceleration_fallback_differentiates_each_finite_run() -> None:
    v = 20.0 + 0.5 * T                                        # a target accelerating at 0.5 m/s^2
    v[(T > 5.0) & (T < 5.5)] = np.nan                         # the radar lost it for half a second
    out = _derivative_of_runs(v, DT, 0.5)
    ok = np.isfinite(v)
    assert np.allclose(out[ok], 0.5) and np.isnan(out[~ok]).all()
    short = np.full(20, np.nan)
    short[3:8] = np.arange(5.0)                               # a run of 5 samples: differentiated
    short[10:14] = np.arange(4.0)                             # of 4: too short, NaN
    r = _derivative_of_runs(short, 1.0, 0.5)
    assert np.allclose(r[3:8], 1.0) and np.isnan(r[10:14]).all() and np.isnan(r[:3]).all()
    f = _frame()
    del f["target_accel"]
    f["speed"], f["target_rel_speed"] = np.full(len(T), 30.0), v - 30.0
    assert context_features(T, f, t0=8.0)["mean_target_accel"] == pytest.approx(0.5)
