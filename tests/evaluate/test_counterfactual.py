"""The counterfactual validation's parts on constructed data, with known answers."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import ks_2samp, wasserstein_distance

from copacc.data.eventset import EventSet
from copacc.data.features import FEATURE_NAMES
from copacc.evaluate.counterfactual import (
    PotentialOverrideRule,
    ValidationConfig,
    compare_groups,
    ks_rows,
    matched_pairs,
    on_window,
    truth_errors,
    wasserstein_rows,
)
from copacc.evaluate.metrics import dtw, dtw_rows

F = list(FEATURE_NAMES)


def _constructed() -> tuple[EventSet, np.ndarray]:
    """40 override events with speed_deficit in [4, 8], time_headway in [1, 2], rel_speed in [-3, 0];
    forced-ACC events placed inside and outside that box; returns the EventSet and the expected mask."""
    rng = np.random.default_rng(0)
    n_o = 40
    X_o = rng.normal(size=(n_o, len(F)))
    X_o[:, F.index("speed_deficit")] = np.linspace(4, 8, n_o)
    X_o[:, F.index("time_headway")] = np.linspace(1, 2, n_o)[::-1]
    X_o[:, F.index("rel_speed")] = np.linspace(-3, 0, n_o)
    # forced events: (speed_deficit, time_headway, rel_speed, inside?)
    cases = [(6, 1.5, -1.5, True), (5, 1.2, -2.5, True), (9.5, 1.5, -1.5, False), (6, 2.6, -1.5, False),
             (6, 1.5, 1.0, False), (2, 0.5, -4.0, False), (7.5, 1.05, -0.2, True), (np.nan, 1.5, -1.5, False)]
    X_f = rng.normal(size=(len(cases), len(F)))
    for i, (d, h, r, _) in enumerate(cases):
        X_f[i, [F.index("speed_deficit"), F.index("time_headway"), F.index("rel_speed")]] = d, h, r
    X = np.vstack([X_o, X_f])
    n = len(X)
    es = EventSet.from_arrays(contexts=X, profiles=np.zeros((n, 5)), durations_s=np.ones(n),
                              mode=["override"] * n_o + ["forced_acc"] * len(cases), trip=["t"] * n, driver=["d"] * n,
                              event=np.arange(n), t0=np.zeros(n), t_end=np.ones(n))
    return es, np.array([c[3] for c in cases])


def test_potential_override_rule_selects_the_contexts_inside_the_override_box() -> None:
    es, expected = _constructed()
    ovr, forced = es.mode == "override", es.mode == "forced_acc"
    rule = PotentialOverrideRule(quantile=0.0).fit(es.contexts[ovr], es.feature_names)
    np.testing.assert_array_equal(rule.select(es.contexts[forced]), expected)
    assert "4 <= speed_deficit <= 8" in rule.describe() and "40 override events" in rule.describe()
    # a 10 % quantile shrinks the box: the event near its corner (7.5, 1.05, -0.2) falls out
    inner = PotentialOverrideRule(quantile=0.1).fit(es.contexts[ovr], es.feature_names)
    assert inner.select(es.contexts[forced]).tolist() == [True, True, False, False, False, False, False, False]


def test_rule_names_an_unknown_feature_and_the_config_its_bad_values() -> None:
    es, _ = _constructed()
    with pytest.raises(ValueError, match="validate.rule_features.*speedy"):
        PotentialOverrideRule(features=("speedy",)).fit(es.contexts, es.feature_names)
    with pytest.raises(ValueError, match="validate.rule_quantile"):
        ValidationConfig(rule_quantile=0.5)


def test_row_distances_equal_scipy_with_ties() -> None:
    rng = np.random.default_rng(3)
    for n, m in ((30, 53), (4, 9), (12, 12)):
        X, Y = np.round(rng.normal(size=(20, n)), 1), np.round(rng.normal(0.4, 1.0, size=(20, m)), 1)
        np.testing.assert_allclose(wasserstein_rows(X, Y), [wasserstein_distance(a, b) for a, b in zip(X, Y)],
                                   atol=1e-12)
        np.testing.assert_allclose(ks_rows(X, Y), [ks_2samp(a, b).statistic for a, b in zip(X, Y)], atol=1e-12)


def test_dtw_rows_equals_the_row_by_row_recursion_exactly() -> None:
    rng = np.random.default_rng(4)
    for n, m in ((100, 100), (7, 3), (1, 5)):
        A, B = rng.normal(size=(9, n)), rng.normal(size=(9, m))
        np.testing.assert_array_equal(dtw_rows(A, B), [dtw(a, b) for a, b in zip(A, B)])


def test_compare_groups_known_distances() -> None:
    rng = np.random.default_rng(5)
    base = rng.normal(size=400)
    frame = lambda x: pd.DataFrame({"velocity_gained": x, "peak_accel": x, "max_jerk": x})
    m = compare_groups({"baseline": frame(base + 2.0), "override": frame(base), "predicted": frame(base.copy())},
                       n_boot=200, seed=0)
    assert m["validate/baseline/wasserstein_peak_accel"] == pytest.approx(2.0)      # a pure shift: W1 = shift
    assert m["validate/predicted/wasserstein_peak_accel"] == pytest.approx(0.0)
    assert m["validate/predicted/ks_peak_accel"] == pytest.approx(0.0)
    lo, hi = m["validate/baseline/wasserstein_peak_accel_lo"], m["validate/baseline/wasserstein_peak_accel_hi"]
    assert lo < 2.0 < hi and hi - lo < 0.6
    assert m["validate/override/n_events"] == 400 and "validate/override/wasserstein_peak_accel" not in m
    assert m["validate/baseline/peak_accel"] == pytest.approx(base.mean() + 2.0)


def test_matched_pairs_one_to_one_closest_first_within_the_maximum() -> None:
    names = ("a", "b")
    A = np.array([[0.0, 0.0], [5.0, 5.0], [0.1, 0.0]])
    B = np.array([[0.05, 0.0], [10.0, 10.0], [5.2, 5.0]])
    p = matched_pairs(A, B, names, names, max_distance=0.2, n_pairs=3)
    assert list(zip(p.a, p.b)) == [(0, 0), (1, 2)]          # (2, 0) is as close, but B row 0 is taken
    assert p.distance.is_monotonic_increasing and (p.distance <= 0.2).all()
    assert len(matched_pairs(A, B, names, names, max_distance=0.2, n_pairs=1)) == 1


def test_truth_errors_on_the_common_window() -> None:
    L = 50
    desired = np.tile(np.sin(np.linspace(0, np.pi, L)), (2, 1))
    ev_dur, pred_dur = np.array([20.0, 10.0]), np.array([10.0, 15.0])
    # the same wish in physical time, written over the predicted durations
    same = on_window(desired, ev_dur, pred_dur.clip(max=ev_dur), L)
    per, H = truth_errors(desired, ev_dur, {"acc": desired, "perfect": np.vstack([same[0], desired[1]])}, pred_dur)
    np.testing.assert_array_equal(H, [10.0, 10.0])
    np.testing.assert_allclose(per["acc"]["mae"], 0.0, atol=1e-12)
    assert per["perfect"]["mae"][0] == pytest.approx(0.0, abs=1e-12)
    assert per["perfect"]["mae"][1] > 0.05         # row 1: the wish over 15 s read on 10 s is not the wish
    with pytest.raises(ValueError, match="longer than the profile"):
        on_window(desired, np.array([5.0, 5.0]), np.array([6.0, 1.0]))
